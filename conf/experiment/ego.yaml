# @package _global_
# Beyond the paper: the paper's network and loss, fed in the agent's own frame. Per step the goal as
# seen from the agent in its heading frame (offset / 10 m and unit bearing) instead of the world
# (x, y, Gx, Gy); the velocity predicted in the heading frame of the last step (x forward, y left).
# The depth view is egocentric: obstacles and the turn they call for are then in one frame, the
# heading is known from the first step, and no absolute map position is there to be memorised.
# See train/inputs.py.
data:
  coordinates: ego
