# `--help` of every app (`override hydra/help: socnav` in each primary config): its own config groups
# with their option files only (common/cli.py, the socnav.config_groups resolver), never the schema
# nodes of the ConfigStore; each primary config gives its own header.
app_name: ${hydra.job.config_name}
header: |
  ${hydra.help.app_name}
footer: |
  Every key, its default and where it lives: conf/README.md. Hydra's own options: --hydra-help.
template: |
  ${hydra.help.header}
  == Configuration groups ==
  Compose your configuration from those groups (group=option)

  ${socnav.config_groups:}

  == Config ==
  Override anything in the config (foo.bar=value)

  $CONFIG

  ${hydra.help.footer}
