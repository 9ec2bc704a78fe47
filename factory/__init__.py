"""socnav-factory: bird's-eye pedestrian tracks -> first-person depth datasets.

The sub-packages follow one sample down the road::

    sources/    raw track files -> world-frame tracks (homography at the border) -> posed population
    scene/      obstacle map + authored geometry -> polygons -> map URDFs: a loaded scene
    render/     PyBullet world, animated humans, the depth camera
    dataset/    the sample schema, tar shards, manifest, output dir life cycle, reader
    run/        a run end to end: work units, workers (local / Ray), ``python -m factory.run``
    synthetic/  random-goal virtual agents (planner + ORCA from crowd/)
    check/      ``python -m factory.check``: verify a dataset

``config.py`` holds the Hydra schemas; ``preview.py`` and ``stats.py`` are tools beside the road.
"""
