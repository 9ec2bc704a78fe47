# @package _global_
# Beyond the paper, thirteenth variant: experiment=egoPaceScan fine-tuned on an expert's closed-loop
# episodes instead of the recorded humans. In the real tracks everyone shares each avoidance and someone
# closes within 1 m in about 1 frame in 90 (docs/results, "What the training data teaches about
# reacting"); closed loop the others replay their tracks and the policy must do all of the avoiding.
# Here every train-split pedestrian is replaced by ORCA among everyone else's replay, exactly as in the
# evaluation (ORCA collides 0.000 times per episode on the test split), and its depth views, positions
# and goal are recorded (evaluate/rollouts.py). Pre-training as egoPaceScan's.
# Made by:
#   python -m evaluate.rollouts datasets.root=<data.root> workers=2
#       -> <data.root>/hotel-real-orca-train, <data.root>/eth-real-orca-train
defaults:
  - egoPaceScan
stages:
  finetune:
    datasets: [hotel-real-orca-train, eth-real-orca-train]
    source: synthetic
