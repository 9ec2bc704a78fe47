# @package policies.sfm
# Social Force Model (evaluate/policies/social_force.py): crowd.social_force.SocialForceParams'
# defaults (Ferrer et al. 2013; change one with policies.sfm.params.agent_range_m=0.8), seeing
# what the camera sees.
defaults:
  - /policy_schema/sfm@_here_
  - _self_

_target_: evaluate.policies.social_force.SocialForcePolicy
_partial_: true
order: 30
paper: sfm
params:
  fov_deg: ${camera.hfov_deg}
  view_range_m: ${camera.max_range_m}
