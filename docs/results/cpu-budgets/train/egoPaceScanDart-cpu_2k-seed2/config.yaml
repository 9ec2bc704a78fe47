model:
  conv_channels:
  - 16
  - 32
  - 64
  - 64
  conv_kernels:
  - 5
  - 3
  - 3
  - 3
  conv_strides:
  - 2
  - 2
  - 2
  - 2
  pool_grid:
  - 4
  - 5
  frame_mlp:
  - 256
  pos_mlp:
  - 64
  - 64
  lstm_hidden: 256
  lstm_layers: 2
  velocity_mlp:
  - 128
  depth_head: true
  decoder_channels:
  - 64
  - 32
  - 16
  frame_activation: relu
  pos_goal_history: all
  frame_norm: none
  views: scan
  pos_goal_dropout: 0.0
  scan_band:
  - 0.5
  - 0.5625
data:
  root: /work/ds
  frames: 10
  input_width_px: 80
  input_height_px: 60
  pool: mean
  pad_start: true
  coordinates: ego_pace
  target_steps: 1
  batch_size: 32
  workers: 1
  shuffle_pool: 64
  run_length: 8
  train_stride: 1
  val_stride: 2
  val_fraction: 0.1
  prefetch_batches: 4
  frame_cache: true
  in_process_when_cached: true
loss:
  k: 0.1
  c: 2.0
  beta_m: 0.5
  depth_reduction: mean
  keyframe_mps: 0.02
stages:
  pretrain:
    datasets:
    - hotel-synthetic-pushed
    - eth-synthetic-pushed
    source: synthetic
    epochs: 2
    lr: 0.001
    enabled: true
    scenes: null
    fraction: 1.0
    max_trajectories: 2000
  finetune:
    datasets:
    - hotel-real-orca-train
    - eth-real-orca-train
    - hotel-real-orca-noise0.2-train
    - eth-real-orca-noise0.2-train
    source: synthetic
    epochs: 3
    lr: 0.0001
    enabled: true
    scenes: null
    fraction: 1.0
    max_trajectories: null
optim:
  betas:
  - 0.9
  - 0.999
  weight_decay: 0.0
  grad_clip_norm: 1.0
seed: 2
device: auto
amp: auto
threads: 1
resume: null
overwrite: false
stop_after_epochs: null
log_every: 20
progress: false
out_dir: null
