# The depth camera: defaults in factory.render.camera.CameraSpec (the paper's 320x240, 135 deg
# horizontal FOV, d_max = 7 m, eye at 1.6 m). Override on the command line, e.g.
# camera.width_px=64 camera.height_px=48, or add an option file beside this one.
defaults:
  - schema
