# @package policies.orca
# RVO/ORCA with full knowledge of the others (evaluate/policies/orca.py). ORCA's parameters are
# crowd.orca.OrcaParams' defaults (change one with policies.orca.params.time_horizon_s=5);
# this file wires the body radius and the speed cap.
defaults:
  - /policy_schema/orca@_here_
  - _self_

_target_: evaluate.policies.orca.OrcaPolicy
_partial_: true       # each worker adds the row's label and the scene context
order: 20             # report rows: gt, orca, sfm, deepsocnav (the paper's order), then cv
paper: orca           # the paper's RVO row (Unity NavMesh RVO; ours: RVO2's ORCA)
params:
  radius_m: ${humans.body_radius_m}
  max_speed_mps: ${episodes.max_speed_mps}
# ORCA keeps exactly the radius it is given; replayed neighbours that change velocity then graze
# the agent at 0.38-0.40 m centre distance (contacts, by the metric's 2 x 0.2 m), so it plans
# with this extra margin (chosen: 5 cm; RVO2 and CrowdNav agents also plan with a margin).
radius_margin_m: 0.05
seed: 0               # symmetry noise of episode i: seed + i
