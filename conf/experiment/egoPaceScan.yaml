# @package _global_
# Beyond the paper, tenth variant: experiment=egoPacePushed seeing each frame as a scan row instead of
# through a CNN (model.views=scan, train.model.ScanEncoder): per column, how near the nearest thing is
# in the band of rows from the horizon down to where the floor would enter the 7 m range. Every
# CNN-fed variant so far came out blind or nearly (train.depth_reliance: all frame units dead, or the
# views worth 7-15% of Lv with no fewer collisions); here the fact an avoiding walker needs (something
# near, in this direction) is one linear layer away from the view. Same data as egoPacePushed.
defaults:
  - egoPacePushed
model:
  views: scan
