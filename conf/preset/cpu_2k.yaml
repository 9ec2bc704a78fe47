# @package _global_
# CPU learning-curve budget 2 (docs/results/learning-curve): preset=cpu's 80x60 inputs and loader,
# pre-training 2 epochs on a fixed budget of 2,000 synthetic trajectories (lowest key hashes), then
# fine-tuning 3 epochs on the train split of hotel-real + eth-real.
defaults:
  - cpu
stages:
  pretrain:
    epochs: 2
    max_trajectories: 2000
  finetune:
    epochs: 3
