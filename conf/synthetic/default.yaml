# Random-goal virtual agents (agents=synthetic | mixed); schema: factory.config.SyntheticConfig.
defaults:
  - schema
trajectories: 600
target_agents: 12
min_start_goal_m: 5.0
goal_radius_m: 0.3
timeout_s: 60.0
speed_mean_mps: 1.5
speed_std_mps: 0.3
speed_min_mps: 0.6
speed_max_mps: 2.2
planner_clearance_margin_m: 0.1
planner_resolution_m: 0.2
waypoint_reach_m: 0.5
spawn_separation_m: 1.0
spawn_tries: 20
lanes: 16
replan_after_s: 2.0
replan_progress_m: 0.5
contact_tolerance_m: 0.005
orca:
  neighbor_dist_m: 10.0
  max_neighbors: 10
  time_horizon_s: 3.0
  time_horizon_obst_s: 2.0
  radius_m: ${humans.body_radius_m}
  max_speed_mps: ${..speed_max_mps}
  symmetry_noise_mps: 1.0e-4
