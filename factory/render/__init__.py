"""Rendering: one PyBullet world per worker (static map, pool of animated humans), the first-person
depth camera's maths, and the closed-form depth of the static scene."""
