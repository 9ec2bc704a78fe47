# Primary config of `python -m train.run` (DeepSocNav trainer).
#   python -m train.run                                   # both stages, preset=cpu
#   python -m train.run -m experiment=full,noAux,T1,halfPreTrain,noPreTrain
#   python -m train.run preset=paper                      # 320x240, paper epochs (GPU)
defaults:
  - train_schema
  - model: deepsocnav
  - data: default
  - loss: default
  - _self_
  - preset: cpu
  - experiment: null

seed: 0               # same for every experiment of a sweep, so ablations differ only in what they ablate
device: auto          # auto (CUDA if available) | cpu | cuda | cuda:N
amp: auto             # mixed precision: auto = on for CUDA only
threads: null         # torch threads per process; null = usable cores / processes on this node
resume: null          # null/auto: a run dir holding this config's run resumes it | PATH: start a fresh run dir from it
overwrite: false      # true: replace the training run in this run dir (another config is refused otherwise)
stop_after_epochs: null  # end this invocation after N epochs (e.g. a cluster time slice); the same command continues
log_every: 20         # optimiser steps between TensorBoard step scalars
progress: true
out_dir: null         # null = Hydra's run / sweep job dir

# Paper: pre-train 15 epochs on synthetic trajectories (Adam, lr 1e-3), fine-tune 10 epochs on the
# BIWI re-creations (Adam, lr 1e-4). Dataset dirs are relative to data.root (factory default
# out_dir names: outputs/datasets/<scene>-<agents>); missing ones are skipped with a warning.
stages:
  pretrain:
    enabled: true
    datasets: [hotel-synthetic, eth-synthetic]
    source: synthetic
    scenes: null
    fraction: 1.0
    epochs: 15
    lr: 0.001
  finetune:
    enabled: true
    datasets: [hotel-real, eth-real]
    source: real
    scenes: null
    fraction: 1.0
    epochs: 10
    lr: 0.0001

optim:
  betas: [0.9, 0.999]
  weight_decay: 0.0
  grad_clip_norm: 1.0

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/train/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        # Where data and outputs live and how a run executes do not name its directory.
        exclude_keys: [seed, resume, overwrite, stop_after_epochs, device, amp, threads, progress, out_dir, log_every, data.root,
                       data.workers, stages.pretrain.datasets, stages.finetune.datasets]
