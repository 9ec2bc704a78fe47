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
  - override hydra/callbacks: closed  # unknown keys refused before anything is written
  - override hydra/help: socnav
  - _self_

data_root: ${oc.env:SOCNAV_DATA_ROOT,null}  # null = ../shared/data next to the repo

hydra:
  help:
    header: |
      socnav-factory (python -m factory.run): a scene's pedestrians -> first-person depth shards + manifest.
        socnav-factory +scene=hotel workers=2          into outputs/datasets/hotel-real (README.md, "Factory runs")
      socnav-preview (python -m factory.preview) takes the same config: socnav-preview +scene=hotel
  # One log for every factory call, appended (outputs/logs/factory.log under the launch directory),
  # not a directory per call: a dataset's config is in its manifest.json, so no .hydra/ copy is kept.
  run:
    dir: outputs/logs
  output_subdir: null
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    name: factory
    chdir: false
    config:
      override_dirname:
        exclude_keys: [out_dir, staging_dir, workers, progress, overwrite, executor, data_root]
