# @package _global_
# CPU preset (a 2-core machine): 80x60 inputs (4x4 block mean of 320x240), 1 + 2 epochs, one loader
# worker. Every window is used (train_stride 1): a trajectory's frames are decoded together, so
# skipping windows costs as much decoding for fewer samples (loader/model ~3x at stride 1, ~1.5x at
# stride 2 here). Budget on Hotel's 18.5k train windows per epoch: ~2.5 min per epoch and experiment
# at the quiet-machine 125-150 windows/s, ~8-11 min at the 27-38 windows/s measured while shared.
# Pre-training uses a fixed budget of 600 synthetic trajectories (the lowest key hashes; halfPreTrain
# keeps 300 of them), whatever the size of the synthetic datasets (the paper's 6,000 at preset=paper).
data:
  input_width_px: 80
  input_height_px: 60
  train_stride: 1
  val_stride: 2
  workers: 1
stages:
  pretrain:
    epochs: 1
    max_trajectories: 600
  finetune:
    epochs: 2
