"""Constant velocity towards the goal: straight at it, at the preferred speed, blind to everyone."""

from __future__ import annotations

import numpy as np

from crowd.orca import preferred_velocities
from evaluate.policies.base import Policy
from evaluate.types import Observation


class ConstantVelocityPolicy(Policy):
    """Walks straight at the goal at ``EpisodeSpec.preferred_speed_mps`` (landing on it, no overshoot).

    It ignores pedestrians and obstacles: the lower bound every avoiding policy must beat.
    """

    def act(self, obs: Observation) -> np.ndarray:
        speed = self.episode.preferred_speed_mps
        return preferred_velocities(obs.position_m[None], obs.goal_m[None], speed, obs.dt_s)[0]
