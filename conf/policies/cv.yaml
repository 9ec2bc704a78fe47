# @package policies.cv
# Constant velocity straight at the goal (evaluate/policies/constant_velocity.py): the lower bound.
defaults:
  - /policy_schema/base@_here_
  - _self_

_target_: evaluate.policies.constant_velocity.ConstantVelocityPolicy
_partial_: true
order: 50
paper: null           # not in the paper
