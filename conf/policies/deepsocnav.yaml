# @package policies.deepsocnav
# A trained DeepSocNav checkpoint (evaluate/policies/deepsocnav.py): one report row per
# checkpoint=... path, its own first-person depth every step.
defaults:
  - /policy_schema/deepsocnav@_here_
  - _self_

_target_: evaluate.policies.deepsocnav.DeepSocNavAgent
_partial_: true       # each worker adds label, context and checkpoint
order: 40
paper: deepsocnav     # with several checkpoints: only the `full` one (others: the ablation table)
per_checkpoint: true
device: cpu
threads: 1            # torch threads per worker process
