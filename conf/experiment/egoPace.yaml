# @package _global_
# Beyond the paper, seventh variant: experiment=egoKeyframe told the walker's pace
# (data.coordinates=ego_pace: per step the goal's distance and bearing in the heading frame and the
# trajectory's pace, path length / duration; train/inputs.py). Closed loop it gets the pace the
# evaluator gives ORCA, Social Force and constant velocity (the replaced pedestrian's preferred
# speed). Measured on egoKeyframe-cpu_2k's 73 test episodes: the half whose time to goal is closest
# to the human's have ADE 0.41 m, the other half 1.32 m; the policy guesses its speed from a history
# that starts at rest, and arrives at every crossing at another time than the human it replaces.
data:
  coordinates: ego_pace
loss:
  keyframe_mps: 0.02
