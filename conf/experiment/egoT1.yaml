# @package _global_
# Beyond the paper, third variant: experiment=ego's heading frame with one frame of history (T = 1).
# With no past positions or views there is nothing to extrapolate: the inertia shortcut (v_{t+1}
# repeats v_t to ~98% on interpolated annotations) is gone by construction, and what is left to
# predict the turn from is the depth view and the goal's bearing. The paper's T1 ablation had no
# heading at T = 1 (world coordinates); here the heading frame gives it.
data:
  coordinates: ego
  frames: 1
