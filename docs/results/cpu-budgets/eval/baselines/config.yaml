datasets:
  root: /work/ds
  names:
  - hotel-real
  - eth-real
camera:
  width_px: 320
  height_px: 240
  hfov_deg: 135.0
  max_range_m: 7.0
  near_m: 0.05
  eye_height_m: 1.6
humans:
  height_m: 1.75
  body_radius_m: 0.2
  stride_length_m: 1.4
  standing_speed_mps: 0.1
episodes:
  split: test
  rate_hz: 10.0
  max_episodes: null
  ped_ids: null
  min_start_goal_m: 1.5
  success_radius_m: 1.5
  end_on_success: false
  arrival_radius_m: 0.1
  time_limit_factor: 2.0
  time_limit_extra_s: 5.0
  max_speed_mps: 2.0
  preferred_speed_mps: null
metrics:
  social_radii_m:
  - 0.5
  - 0.75
  - 1.0
  social_costs:
  - 1.0
  - 0.5
  - 0.1
planner:
  enabled: true
  clearance_margin_m: 0.1
  resolution_m: 0.1
  waypoint_reach_m: 0.5
report:
  bootstrap:
    resamples: 10000
    seed: 0
    confidence: 0.95
  reference: null
  plots: true
  videos: 0
  video_every: 2
  video_width_px: 480
policies:
  orca:
    _target_: evaluate.policies.orca.OrcaPolicy
    _partial_: true
    order: 20
    paper: orca
    per_checkpoint: false
    params:
      _target_: crowd.orca.OrcaParams
      neighbor_dist_m: 10.0
      max_neighbors: 10
      time_horizon_s: 3.0
      time_horizon_obst_s: 2.0
      radius_m: 0.2
      max_speed_mps: 2.0
      symmetry_noise_mps: 0.0001
    radius_margin_m: 0.05
    seed: 0
  sfm:
    _target_: evaluate.policies.social_force.SocialForcePolicy
    _partial_: true
    order: 30
    paper: sfm
    per_checkpoint: false
    params:
      _target_: crowd.social_force.SocialForceParams
      relaxation_per_s: 2.3
      agent_strength_mps2: 2.66
      agent_range_m: 0.79
      agent_distance_m: 0.4
      agent_anisotropy: 0.59
      obstacle_strength_mps2: 50.0
      obstacle_range_m: 0.2
      obstacle_distance_m: 0.0
      obstacle_anisotropy: 1.0
      fov_deg: 135.0
      view_range_m: 7.0
      anticipation_s: 2.0
  gt:
    _target_: evaluate.policies.ground_truth.GroundTruthPolicy
    _partial_: true
    order: 10
    paper: gt
    per_checkpoint: false
  cv:
    _target_: evaluate.policies.constant_velocity.ConstantVelocityPolicy
    _partial_: true
    order: 50
    paper: null
    per_checkpoint: false
checkpoint: null
data_root: null
out_dir: /work/evals/sight-baselines
workers: 1
progress: true
