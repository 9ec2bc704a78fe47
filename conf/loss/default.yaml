# L = Lv + k LD, w(t) = c if min(p_t) < beta else 1 (paper eqs. 3-4; k = 0.1, c = 2).
# beta = beta_m / d_max; the floor is always seen at <= 0.884 m, so 0.5 m (beta = 0.071 at
# d_max = 7 m) marks genuinely close frames: 28% of Hotel's (see train/loss.py).
# The values are the schema defaults (train/config.py); override any key with <group>.<key>=...
defaults:
  - schema
