# @package _global_
# CPU preset (a 2-core machine): 80x60 inputs (4x4 block mean of 320x240), 1 + 1 epochs, one loader
# worker, so the five-experiment ablation multirun fits in 2 hours. Every window is used
# (train_stride 1): a trajectory's frames are decoded together, so skipping windows costs as much
# decoding for fewer samples (loader/model ~3x at stride 1, ~1.5x at stride 2 here).
# Pre-training uses a fixed budget of 600 synthetic trajectories (the lowest key hashes; halfPreTrain
# keeps 300 of them), whatever the size of the synthetic datasets (the paper's 6,000 at preset=paper):
# ~52k windows (600 trajectories of ~65 frames on Hotel, ~128 on ETH). Fine-tuning on the train split
# of hotel-real + eth-real: ~48k windows per epoch. At 80-140 windows/s (the full model with its
# loader; T1 and noAux ~1.3-1.4x faster) one experiment takes 12-20 min.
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
    epochs: 1
