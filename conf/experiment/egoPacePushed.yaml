# @package _global_
# Beyond the paper, eighth variant: experiment=egoPace pre-trained on synthetic walkers that need their
# eyes more. Every network so far learned to ignore its views (train.depth_reliance): on the default
# synthetic data (12 walkers at once, no noise) the next velocity in the heading frame is "forward at the
# pace, turned toward the goal", which the goal's bearing gives without looking. This data has twice the
# crowd (synthetic.target_agents=24: more walkers to avoid, which only the views show) and DART-style
# pushes (synthetic.push_every_s=3: walkers turned off their line for 0.5 s and recovering around what is
# near). Made by (1,000 agents per scene, the whole cpu_2k pre-training budget):
#   python -m factory.run +scene=<hotel|eth> agents=synthetic synthetic.trajectories=1000 \
#       synthetic.target_agents=24 synthetic.push_every_s=3 workers=2 out_dir=<data.root>/<scene>-synthetic-pushed
defaults:
  - egoPace
stages:
  pretrain:
    datasets: [hotel-synthetic-pushed, eth-synthetic-pushed]
