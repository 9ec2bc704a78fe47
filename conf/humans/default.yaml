# Pedestrian bodies and gait: defaults in factory.render.humans.HumansConfig.
defaults:
  - schema
