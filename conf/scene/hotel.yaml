# ETH BIWI seq_hotel (Pellegrini et al. 2009): tram stop on Bahnhofstrasse, Zurich.
# @package scene
defaults:
  - schema
name: hotel
source:
  type: biwi_obsmat
  path: ewap_dataset/seq_hotel/obsmat.txt
  groups: ewap_dataset/seq_hotel/groups.txt
homography: ewap_dataset/seq_hotel/H.txt
pixel_order: row_col
obstacle_map: ewap_dataset/seq_hotel/map.png
reference_image: ewap_dataset/seq_hotel/reference.png
geometry: hotel/geometry.yaml
