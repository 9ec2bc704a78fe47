# @package _global_
# Beyond the paper, sixth variant: experiment=egoKeyframe with a layer-normalised frame embedding
# (model.frame_norm=layer: the frame MLP's last linear layer feeds a LayerNorm instead of a ReLU).
# Every earlier variant came out of pre-training with almost all of its 256 frame-embedding units
# never positive (train.depth_reliance), i.e. blind; a normalised embedding has zero mean and unit
# variance per frame, so no unit can stop passing signal and gradient for good.
data:
  coordinates: ego
loss:
  keyframe_mps: 0.02
model:
  frame_norm: layer
