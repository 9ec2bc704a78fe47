# Primary config of `python -m factory.run` (and factory.preview / bench).
# Choose a scene with +scene=NAME (hotel | eth | zara01). Every key and its default is in
# factory/config.py (FactoryConfig and the group schemas; conf/README.md says where each lives);
# `python -m factory.run +scene=hotel --cfg job` prints the composed config.
defaults:
  - factory_schema
  - camera: default
  - humans: default
  - writer: default
  - synthetic: default
  - _self_

data_root: ${oc.env:SOCNAV_DATA_ROOT,null}  # null = ../shared/data next to the repo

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
