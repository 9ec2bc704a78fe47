# Random-goal virtual agents (agents=synthetic | mixed): defaults in factory.config.SyntheticConfig,
# ORCA's in crowd.orca.OrcaParams. Only the values tied to other keys are set here.
defaults:
  - schema
orca:
  radius_m: ${humans.body_radius_m}
  max_speed_mps: ${..speed_max_mps}
