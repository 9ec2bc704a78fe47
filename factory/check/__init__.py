"""``python -m factory.check``: verify a dataset (manifest, tar structure, every sample) without
extracting or unpickling anything."""
