# DeepSocNav (de Vicente & Soto): per-frame CNN + MLP, (x, y, Gx, Gy) MLP, 2-layer LSTM, velocity
# MLP head and next-depth decoder head. The paper gives no layer sizes; these suit 80x60 inputs
# (4 stride-2 convs: 60x80 -> 4x5). preset=paper deepens the CNN and decoder for 320x240.
# The values are the schema defaults (train/config.py); override any key with <group>.<key>=...
defaults:
  - schema
