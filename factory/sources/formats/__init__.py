"""One module per raw track format, each registering its reader (:mod:`factory.sources.registry`)."""
