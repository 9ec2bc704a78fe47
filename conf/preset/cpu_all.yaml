# @package _global_
# CPU learning-curve budget 3 (docs/results/): preset=cpu's 80x60 inputs and loader, pre-training
# 2 epochs on every synthetic train-split trajectory (the paper's 6,000 agents, 90% of them in the train
# split; ~920k windows), then fine-tuning 3 epochs on the train split of hotel-real + eth-real.
# (The paper's own schedule, 15 + 10 epochs at 320x240, is preset=paper.)
defaults:
  - cpu
stages:
  pretrain:
    epochs: 2
    max_trajectories: null
  finetune:
    epochs: 3
