"""Project-wide plumbing shared by factory, crowd, train, evaluate and bench: user-facing errors,
entry-point behaviour, logging, silencing C output, storage URLs, config and data locations, hashes."""
