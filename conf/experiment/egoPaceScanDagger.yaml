# @package _global_
# Beyond the paper, fourteenth variant: experiment=egoPaceScanOrca with one round of DAgger (Ross et al.
# 2011). The learner imitating ORCA leaves ORCA's states closed loop; here the egoPaceScanOrca checkpoint of
# the same seed drives every train-split episode, ORCA says at every step what it would do in the state
# the learner is in (the samples' target_vx_mps / target_vy_mps), and fine-tuning imitates ORCA on both
# sets: its own episodes and the learner's, labelled (their ped ids offset by 10,000: a stage's sample keys
# must be unique). Pre-training as egoPaceScan's.
# Made by (s = this run's seed; <run> = the egoPaceScanOrca run of seed s):
#   python -m evaluate.rollouts datasets.root=<data.root> 'policies=[deepsocnav,orca]' \
#       rollouts.label_policy=orca checkpoint=<run> rollouts.name=dagger1-seed<s> rollouts.id_offset=10000 workers=2
#       -> <data.root>/hotel-real-dagger1-seed<s>, <data.root>/eth-real-dagger1-seed<s>
defaults:
  - egoPaceScanOrca
stages:
  finetune:
    datasets: [hotel-real-orca-train, eth-real-orca-train, "hotel-real-dagger1-seed${seed}",
               "eth-real-dagger1-seed${seed}"]
