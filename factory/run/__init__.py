"""A factory run end to end (``python -m factory.run``): population -> work units -> workers (local
process pool or Ray) -> partial shards -> final shards and manifest."""
