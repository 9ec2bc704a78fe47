# @package _global_
# CPU budget: preset=cpu_2k trained twice as long (docs/results, "The tenth variant at twice the
# epochs"): pre-training 4 epochs on the same 2,000 synthetic trajectories, fine-tuning 6 epochs on the
# train split of hotel-real + eth-real. ~1 h per run on one core of this machine.
defaults:
  - cpu_2k
stages:
  pretrain:
    epochs: 4
  finetune:
    epochs: 6
