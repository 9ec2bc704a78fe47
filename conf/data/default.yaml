# Windows of T frames of one pedestrian + the next frame and next velocity (train/windows.py).
# The values are the schema defaults (train/config.py); override any key with <group>.<key>=...
defaults:
  - schema
