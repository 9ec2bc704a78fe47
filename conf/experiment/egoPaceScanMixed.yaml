# @package _global_
# Beyond the paper, eleventh variant: experiment=egoPaceScan pre-trained on walkers that must dodge
# people who do not dodge back. In every synthetic dataset so far each walker meets only other ORCA
# walkers, which take half of every avoidance (crowd/orca.py: a reactive neighbour's share is 0.5),
# and the real tracks show humans who avoid each other too; closed loop the others replay their tracks
# and take none of it. Here the synthetic walkers (1,000 per scene, 24 at once, pushed every 3 s as in
# egoPacePushed) walk among the replayed real pedestrians, who are non-reactive neighbours: against
# them a walker does all of the avoiding (agents=mixed; only the synthetic walkers are recorded).
# Made by:
#   python -m factory.run +scene=<hotel|eth> agents=mixed select.source=synthetic \
#       synthetic.trajectories=1000 synthetic.target_agents=24 synthetic.push_every_s=3 workers=2 \
#       out_dir=<data.root>/<scene>-mixed-pushed
defaults:
  - egoPaceScan
stages:
  pretrain:
    datasets: [hotel-mixed-pushed, eth-mixed-pushed]
