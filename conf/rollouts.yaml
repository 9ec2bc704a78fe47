# Primary config of `python -m evaluate.rollouts`: a policy's closed-loop episodes recorded as a training
# dataset (evaluate/rollouts.py). Everything is conf/evaluate.yaml's (the same episodes, rules, crowd and
# camera) but the defaults below: ORCA on the train split. Where each dataset goes: rollouts.* there.
#   python -m evaluate.rollouts datasets.root=/data workers=2     # /data/<dataset>-orca-train per dataset
defaults:
  - evaluate
  - override policies: [orca]
  - _self_

episodes:
  split: train

hydra:
  run:
    dir: outputs/rollouts/${now:%Y-%m-%d_%H-%M-%S}
  help:
    header: |
      socnav-rollouts (python -m evaluate.rollouts): a policy's closed-loop episodes (default ORCA, train split) recorded as training datasets.
        socnav-rollouts workers=2        outputs/datasets/<dataset>-orca-train per dataset (rollouts.* keys; evaluate.yaml's otherwise)
