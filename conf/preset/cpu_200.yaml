# @package _global_
# CPU learning-curve budget 0 (docs/results/): preset=cpu with pre-training on a fixed budget of 200
# synthetic trajectories (lowest key hashes) instead of 600, 1 epoch each stage (~17k pre-training +
# ~48k fine-tuning windows). The smallest point of the learning curve; a few minutes on 2 cores.
defaults:
  - cpu
stages:
  pretrain:
    max_trajectories: 200
