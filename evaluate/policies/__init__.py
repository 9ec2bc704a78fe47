"""Policies behind one interface, ``act(observation) -> velocity`` (see :mod:`.base`).

Each is one module here and one config file ``conf/policies/<name>.yaml`` (:mod:`.registry`):

=============  ==========================================================================
name           policy
=============  ==========================================================================
deepsocnav     :class:`.deepsocnav.DeepSocNavAgent`: a trained checkpoint, first-person depth
orca           :class:`.orca.OrcaPolicy`: RVO/ORCA with full knowledge (shared crowd.orca)
sfm            :class:`.social_force.SocialForcePolicy`: Social Force Model, visual range only
gt             :class:`.ground_truth.GroundTruthPolicy`: the recorded track (reference row)
cv             :class:`.constant_velocity.ConstantVelocityPolicy`: straight at the goal
=============  ==========================================================================
"""

from __future__ import annotations

from evaluate.policies.base import PlannerConfig, Policy, PolicyContext

__all__ = ["PlannerConfig", "Policy", "PolicyContext"]
