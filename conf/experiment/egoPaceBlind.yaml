# @package _global_
# The control for experiment=egoPace: the same network, inputs and loss with every depth frame replaced
# by zeros (model.views=blank), in training and closed loop alike. Every variant so far measured nearly
# blind (train.depth_reliance: swapping the views moves its predictions by <= 0.1 m/s); this run asks
# the closed-loop question directly: is egoPace, paired on the same 73 test episodes, any different
# from a policy that cannot see at all?
defaults:
  - egoPace
model:
  views: blank
