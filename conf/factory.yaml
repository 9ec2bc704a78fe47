# Primary config of `python -m factory.run` (and factory.preview / bench).
# Choose a scene with +scene=NAME (hotel | eth | zara01).
defaults:
  - factory_schema
  - camera: default
  - humans: default
  - writer: default
  - synthetic: default
  - _self_

agents: real          # real | synthetic | mixed
data_root: ${oc.env:SOCNAV_DATA_ROOT,null}  # null = ../shared/data next to the repo
out_dir: null         # null = outputs/datasets/<scene>-<agents> under the launch directory; or an fsspec URL (s3://...)
staging_dir: null     # remote out_dir only: where it is rendered before publishing; null = outputs/staging/<url hash>
workers: 1
executor: local       # local (process pool) | ray (see docs/scaling.md; ray.* settings)
unit_size: 8          # recorded pedestrians per work unit (the resume / parallel grain)
rate_hz: 10.0         # factory grid: tracks are resampled to it by interpolation
seed: 0
test_fraction: 0.1    # share of trajectories in the test split (seeded hash of scene+id)
overwrite: false
progress: true

hydra:
  run:
    dir: outputs/hydra/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [out_dir, staging_dir, workers, progress, overwrite, executor, data_root]
