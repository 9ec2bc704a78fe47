# @package _global_
# Beyond the paper, fifteenth variant: experiment=egoPaceScanOrca with DART (Laskey et al. 2017) instead of
# DAgger. The learner imitating ORCA drifts off ORCA's states closed loop; here ORCA itself drives every
# train-split episode a second time with AR(1) noise on its velocity (0.2 m/s per component, correlated over
# 1 s: evaluate/driver_noise.py), and each step's label is ORCA's clean choice in the state it was pushed
# into (the samples' target_vx_mps / target_vy_mps): the data shows how to come back and how to avoid someone
# one was pushed towards. Unlike DAgger it needs no learner, so one dataset serves every seed. Fine-tuning
# imitates ORCA on both sets, its clean episodes and the pushed ones (ped ids offset by 10,000: a stage's
# sample keys must be unique). Pre-training as egoPaceScan's.
# Made by:
#   python -m evaluate.rollouts datasets.root=<data.root> rollouts.driver_noise.std_mps=0.2 \
#       rollouts.id_offset=10000 workers=2
#       -> <data.root>/hotel-real-orca-noise0.2-train, <data.root>/eth-real-orca-noise0.2-train
defaults:
  - egoPaceScanOrca
stages:
  finetune:
    datasets: [hotel-real-orca-train, eth-real-orca-train, hotel-real-orca-noise0.2-train,
               eth-real-orca-noise0.2-train]
