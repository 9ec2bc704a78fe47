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
rollouts:
  out_root: null
  name: null
  label_policy: null
  unit_episodes: 16
  id_offset: 0
  png_compression: 3
  overwrite: false
  driver_noise:
    std_mps: 0.0
    correlation_s: 1.0
    seed: 0
policies:
  deepsocnav:
    _target_: evaluate.policies.deepsocnav.DeepSocNavAgent
    _partial_: true
    order: 40
    paper: deepsocnav
    per_checkpoint: true
    device: cpu
    threads: 1
checkpoint: /work/runs/egoPaceScanDart-cpu_2k-seed2
data_root: null
out_dir: /work/evals/egoPaceScanDart-cpu_2k-seed2
workers: 1
progress: false
