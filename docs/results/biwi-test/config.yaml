scenes:
  hotel:
    name: hotel
    source:
      type: biwi_obsmat
      path: ewap_dataset/seq_hotel/obsmat.txt
      annotation_hz: 2.5
      video_fps: null
      groups: ewap_dataset/seq_hotel/groups.txt
      image_size_px: null
    homography: ewap_dataset/seq_hotel/H.txt
    pixel_order: row_col
    obstacle_map: ewap_dataset/seq_hotel/map.png
    reference_image: ewap_dataset/seq_hotel/reference.png
    geometry: hotel/geometry.yaml
    bounds_m: null
    obstacle_height_m: 2.0
    simplify_tolerance_m: 0.03
    min_obstacle_area_m2: 0.005
  eth:
    name: eth
    source:
      type: biwi_obsmat
      path: ewap_dataset/seq_eth/obsmat.txt
      annotation_hz: 2.5
      video_fps: null
      groups: ewap_dataset/seq_eth/groups.txt
      image_size_px: null
    homography: ewap_dataset/seq_eth/H.txt
    pixel_order: row_col
    obstacle_map: ewap_dataset/seq_eth/map.png
    reference_image: ewap_dataset/seq_eth/reference.png
    geometry: eth/geometry.yaml
    bounds_m: null
    obstacle_height_m: 2.0
    simplify_tolerance_m: 0.03
    min_obstacle_area_m2: 0.005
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
  scenes:
  - hotel
  - eth
  split: test
  seed: 0
  test_fraction: 0.1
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
  clearance_m: 0.3
  resolution_m: 0.1
  waypoint_reach_m: 0.5
orca:
  neighbor_dist_m: 10.0
  max_neighbors: 10
  time_horizon_s: 3.0
  time_horizon_obst_s: 2.0
  radius_margin_m: 0.05
  seed: 0
sfm:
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
deepsocnav:
  device: cpu
  threads: 1
report:
  plots: true
  videos: 1
  video_every: 2
  video_width_px: 480
policies:
- deepsocnav
- orca
- sfm
- gt
- cv
checkpoint:
- /work/trainwt/multirun/train/2026-12-14_04-20-28/experiment=full/checkpoints/policy.pt
- /work/trainwt/multirun/train/2026-12-14_04-20-28/experiment=noAux/checkpoints/policy.pt
- /work/trainwt/multirun/train/2026-12-14_04-20-28/experiment=T1/checkpoints/policy.pt
- /work/trainwt/multirun/train/2026-12-14_04-20-28/experiment=halfPreTrain/checkpoints/policy.pt
- /work/trainwt/multirun/train/2026-12-14_04-20-28/experiment=noPreTrain/checkpoints/policy.pt
data_root: null
out_dir: /tmp/runs/eval-biwi
workers: 2
progress: true
