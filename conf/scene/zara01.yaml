# UCY Crowds-by-Example, Zara 1 (Lerner et al. 2007). No obstacle map ships with it.
# @package scene
defaults:
  - schema
name: zara01
source:
  type: ucy_vsp
  path: ucy/zara01/annotation.vsp
  image_size_px: [720, 576]
homography: ucy/zara01/H.txt  # pixel_order: the default col_row (checked on the data: factory/sources/formats/ucy.py)
# No map, so the world extent is set here: reference.png through H.txt (image pixels, col_row)
# spans x -10.84..7.85, y 4.77..18.03 m; the tracks x -10.82..7.84, y 6.17..18.04.
bounds_m: [-11.5, 8.5, 4.0, 18.7]
reference_image: ucy/zara01/reference.png
geometry: zara01/geometry.yaml
