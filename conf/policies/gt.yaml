# @package policies.gt
# Ground-truth replay (evaluate/policies/ground_truth.py): the reference row.
defaults:
  - /policy_schema/base@_here_
  - _self_

_target_: evaluate.policies.ground_truth.GroundTruthPolicy
_partial_: true
order: 10
paper: gt
