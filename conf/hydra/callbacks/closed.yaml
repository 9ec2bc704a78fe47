# Selected by every primary config (`override hydra/callbacks: closed`): a key no schema declares,
# `+` additions included, is refused with one line before Hydra writes anything (common/cli.py).
closed_config:
  _target_: common.cli.ClosedConfig
