# Primary config of `python -m evaluate.run` (closed-loop evaluation on the test split of factory datasets).
#   python -m evaluate.run policies=[orca,sfm,gt,cv] workers=2
#   python -m evaluate.run checkpoint=runs/full/model.pt policies=[deepsocnav,orca,sfm,gt,cv]
#   python -m evaluate.run checkpoint=[runs/full/model.pt,runs/noAux/model.pt] policies=[deepsocnav]
# The evaluated datasets' manifests give the split and the crowd (the raw tracks under data_root,
# checked against the sha256 they were made from); evaluate only one with datasets.names=[hotel-real],
# add UCY with datasets.names=[hotel-real,eth-real,zara01-real]. Each policy is a file of
# conf/policies/ (its settings under policies.<name>). Where the defaults live: conf/README.md.
defaults:
  - evaluate_schema
  - camera: default     # the factory's camera and bodies: must be the datasets' (checked)
  - humans: default
  - policies: [orca, sfm, gt, cv]
  - override hydra/callbacks: closed  # unknown keys refused before anything is written
  - override hydra/help: socnav
  - _self_

datasets:
  root: outputs/datasets  # the factory's default out_dir layout, relative to the launch directory
  names: [hotel-real, eth-real]

episodes:
  split: test           # the factory's split, as each dataset's manifest drew it (seed, test_fraction)
  rate_hz: 10.0         # paper: DeepSocNav controls the agent at 10 Hz (must be the datasets' rate)
  max_episodes: null
  ped_ids: null
  min_start_goal_m: 1.5 # a pedestrian starting inside its goal circle is no episode (counted)
  success_radius_m: 1.5 # paper: goal = circular area of radius 1.5 m
  end_on_success: false # true: an episode ends on entering the goal circle (FDE is then ~1.5 m)
  arrival_radius_m: 0.1 # otherwise it ends this close to the goal, or on passing it inside the circle
  time_limit_factor: 2.0  # time limit = 2 x GT duration + 5 s
  time_limit_extra_s: 5.0
  max_speed_mps: 2.0
  preferred_speed_mps: null  # null = the replaced pedestrian's mean speed (ORCA, SFM, CV)

metrics:                # paper (Metrics): personal circles r1, r2, r3 and the costs c1, c2, c3 inside them
  social_radii_m: [0.5, 0.75, 1.0]
  social_costs: [1.0, 0.5, 0.1]

planner:                # the global grid path ORCA and SFM head along (crowd.planner.GridPlanner)
  enabled: true
  clearance_margin_m: 0.1  # the path keeps humans.body_radius_m + this from obstacles and bounds
  resolution_m: 0.1
  waypoint_reach_m: 0.5

report:
  bootstrap:            # the intervals of every table: percentile bootstrap over episodes (evaluate/statistics.py)
    resamples: 10000
    seed: 0
    confidence: 0.95
  reference: null       # the policy every other is compared with, paired (report.reference=orca); null = cv if evaluated
  plots: true
  videos: 2             # episodes per scene and policy with a GIF (top view + depth view)
  video_every: 2        # control steps per GIF frame
  video_width_px: 480   # width of the top-view half of a GIF frame

rollouts:               # python -m evaluate.rollouts only (conf/rollouts.yaml): episodes recorded as a dataset
  out_root: null        # each dataset's into <out_root>/<dataset>-<name>; null = datasets.root
  name: null            # null = <policy>[-<label_policy>]-<split>, e.g. orca-train
  label_policy: null    # e.g. orca (also in policies): its velocity in each visited state is the target (DAgger)
  unit_episodes: 16     # episodes per committed block (an interrupted run resumes after the last one)
  id_offset: 0          # sample ped_id = the replaced pedestrian's + this (a trained stage's keys must be unique)
  png_compression: 3    # the factory's writer.png_compression
  overwrite: false
  driver_noise:         # DART (evaluate/driver_noise.py): AR(1) noise added to the driver's velocity, its clean
    std_mps: 0.0        #   choice the label (without label_policy); per-component std, m/s; 0 = off
    correlation_s: 1.0  #   correlation time, s (0 = white)
    seed: 0             #   with each episode's key, seeds its noise

checkpoint: null        # a checkpoint file, a training run / multirun dir, or a list of them
data_root: ${oc.env:SOCNAV_DATA_ROOT,null}  # the raw data; null = ../shared/data next to the repo
out_dir: null           # null = <hydra run dir>/report
workers: 1
progress: true

hydra:
  help:
    header: |
      socnav-evaluate (python -m evaluate.run): closed-loop evaluation of policies on factory datasets' test split.
        socnav-evaluate policies=[orca,sfm,gt,cv] workers=2     a report under outputs/evaluate/<time>/report
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
