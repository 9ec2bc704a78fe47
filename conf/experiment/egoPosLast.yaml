# @package _global_
# Beyond the paper, fourth variant: experiment=ego with T = 10 views but the goal (in the heading frame)
# given for the last step only (model.pos_goal_history=last: earlier steps' position/goal features are
# zeros). With every step's goal offset, the network reads its own past motion off the features and
# repeats it (the inertia shortcut; train.depth_reliance finds its views nearly unused); here the past
# motion is in the ten views alone, so predicting the next step requires looking. Unlike egoT1 the
# history is kept, in the views.
data:
  coordinates: ego
model:
  pos_goal_history: last
