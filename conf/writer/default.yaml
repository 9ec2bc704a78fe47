# WebDataset shard writer: defaults in factory.config.WriterConfig.
defaults:
  - schema
