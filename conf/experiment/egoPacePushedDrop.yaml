# @package _global_
# Beyond the paper, ninth variant: experiment=egoPacePushed with half the training windows told nothing
# of where they are going (model.pos_goal_dropout=0.5: every step's goal distance, bearing and pace zeroed
# in that window, training only). egoPacePushed, like every variant before it, came out blind (256 of 256
# frame units dead; its velocity a function of goal and pace alone). On a dropped window the next
# velocity can only be read from the views (the speed from how the scene moves, the turn from what is
# ahead), so the frame encoder is paid for carrying it; closed loop the goal and pace are always given.
defaults:
  - egoPacePushed
model:
  pos_goal_dropout: 0.5
