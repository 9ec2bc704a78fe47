# @package _global_
# Beyond the paper, twelfth variant: experiment=egoPaceScan pre-trained on walkers that each take the whole
# of every avoidance (synthetic.orca.reactive_share=1.0; ORCA's reciprocity is 0.5, each of two walkers
# doing half). Closed loop the others replay their tracks and take none of it, and the mixed data of
# egoPaceScanMixed did not change that much: python -m factory.encounters counts its closing encounters
# with a replayed pedestrian at 1/10 of those with another walker. Here every encounter is one the
# walker resolves as if the other did not react. Same crowd and pushes as egoPacePushed. Made by:
#   python -m factory.run +scene=<hotel|eth> agents=synthetic synthetic.trajectories=1000 \
#       synthetic.target_agents=24 synthetic.push_every_s=3 synthetic.orca.reactive_share=1.0 workers=2 \
#       out_dir=<data.root>/<scene>-synthetic-pushed-whole
defaults:
  - egoPaceScan
stages:
  pretrain:
    datasets: [hotel-synthetic-pushed-whole, eth-synthetic-pushed-whole]
