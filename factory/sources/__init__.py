"""Track sources: raw annotation files -> world-frame tracks -> the posed population of a run.

A reader (one module per dataset format in :mod:`.formats`, registered by name in :mod:`.registry`)
turns one scene's raw annotation file into a :class:`~factory.sources.tracks.TrackSet` of world-frame
tracks (metres, seconds), applying the scene's homography once, at the border
(:mod:`.homography`); :mod:`.parsing` holds the rules every reader shares; :mod:`.population`
poses everyone who walks on the factory's frame grid::

    track_set = registry.load_scene_tracks(cfg.scene, data_root)
"""
