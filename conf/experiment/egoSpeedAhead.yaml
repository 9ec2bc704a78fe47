# @package _global_
# Beyond the paper, second variant: experiment=ego's heading frame, with the agent's own speed among
# the inputs (|g| / 10 m, unit bearing, |v| / 2 m/s: the network need not read its speed off tiny
# position steps) and a target 0.5 s ahead (the mean velocity over the next 5 steps at 10 Hz instead
# of v_{t+1}, which repeats v_t to 98% on interpolated annotations). See train/inputs.py.
data:
  coordinates: ego_speed
  target_steps: 5
