# ETH BIWI seq_eth (Pellegrini et al. 2009): entrance of the ETH main building.
# @package scene
defaults:
  - schema
name: eth
source:
  type: biwi_obsmat
  path: ewap_dataset/seq_eth/obsmat.txt
  groups: ewap_dataset/seq_eth/groups.txt
homography: ewap_dataset/seq_eth/H.txt
pixel_order: row_col
obstacle_map: ewap_dataset/seq_eth/map.png
reference_image: ewap_dataset/seq_eth/reference.png
geometry: eth/geometry.yaml
