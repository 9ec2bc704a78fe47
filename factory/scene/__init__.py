"""A scene: the dataset's obstacle map and hand-authored geometry in world metres, and the URDFs a
PyBullet world loads (``load.load_scene`` ties them to the scene's tracks)."""
