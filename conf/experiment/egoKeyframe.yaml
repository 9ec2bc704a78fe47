# @package _global_
# Beyond the paper, fifth variant: experiment=ego with every window also weighted
# 1 + ||v_{t+1} - v_t|| / keyframe_mps, normalised to mean 1 per batch (train/loss.py). Repeating the
# current velocity explains almost all of v_{t+1} on the 10 Hz replays, so a plain mean is dominated
# by windows the inertia shortcut already gets right; here the windows where the walker changes
# course, which the depth view is needed for, count more (at 0.02 m/s the 10% that change most carry
# 30% of Hotel's weight instead of 10%).
data:
  coordinates: ego
loss:
  keyframe_mps: 0.02
