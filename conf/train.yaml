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
  - override hydra/callbacks: closed  # unknown keys refused before anything is written
  - override hydra/help: socnav

# Top-level keys (seed, device, amp, threads, resume, overwrite, stop_after_epochs, log_every, progress,
# out_dir) and the groups model/, data/, loss/ and optim keep their defaults in their schemas
# (train/config.py: TrainConfig, ModelConfig, DataConfig, LossConfig, OptimConfig); this file holds
# what only the stages have: their datasets, source, epochs and learning rates (conf/README.md).

# Paper: pre-train 15 epochs on synthetic trajectories (Adam, lr 1e-3), fine-tune 10 epochs on the
# BIWI re-creations (Adam, lr 1e-4). Dataset dirs are relative to data.root (factory default
# out_dir names: outputs/datasets/<scene>-<agents>); missing ones are skipped with a warning.
stages:
  pretrain:
    datasets: [hotel-synthetic, eth-synthetic]
    source: synthetic
    epochs: 15
    lr: 0.001
  finetune:
    datasets: [hotel-real, eth-real]
    source: real
    epochs: 10
    lr: 0.0001

hydra:
  help:
    header: |
      socnav-train (python -m train.run): the DeepSocNav trainer (pre-training on synthetic, fine-tuning on real).
        socnav-train out_dir=runs/a         a run dir; the same command again resumes it (README.md, "Try it small")
  run:
    # The run directory: out_dir when given (so its run.log is inside it), else a new one.
    dir: ${socnav.first_set:${out_dir},outputs/train/${now:%Y-%m-%d_%H-%M-%S}}
  # No .hydra/ copy: Hydra would write it before the trainer can refuse a command whose config differs
  # from the run's, leaving a config.yaml the run never trained with; the trainer writes config.yaml.
  output_subdir: null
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
