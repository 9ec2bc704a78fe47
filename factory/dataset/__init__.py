"""A factory dataset on disk: the sample schema (``samples``), deterministic tar shards, the manifest,
the output directory's life cycle (fresh, resumable, complete), publishing to remote storage, and
reading it back."""
