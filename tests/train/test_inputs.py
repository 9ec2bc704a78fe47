"""Coordinate features and velocity targets (train.inputs), on hand-computed cases."""

from __future__ import annotations

import numpy as np

from train.inputs import PositionNormaliser, step_features, velocity_targets

NORMALISER = PositionNormaliser(-10.0, 10.0, -10.0, 10.0)


def test_targets_are_the_next_velocity_or_the_mean_of_the_next_k() -> None:
    v = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0], [4.0, 1.0], [5.0, 2.0]])
    heading = np.zeros(5)
    np.testing.assert_array_equal(velocity_targets("world", v, heading), [[2, 0], [3, 1], [4, 1], [5, 2], [0, 0]])
    ahead = velocity_targets("world", v, heading, steps=3)
    np.testing.assert_allclose(ahead[:4], [[3, 2 / 3], [4, 4 / 3], [4.5, 1.5], [5, 2]])  # fewer at the end
    turned = velocity_targets("ego", v, np.full(5, np.pi / 2), steps=1)  # facing +y: world +x is to the right
    np.testing.assert_allclose(turned[0], [0.0, -2.0], atol=1e-6)


def test_ego_speed_features_give_distance_bearing_and_speed() -> None:
    xy, goal = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 4.0])
    heading, velocity = np.array([np.pi / 2, np.pi / 2]), np.array([[0.0, 1.5], [0.3, 0.4]])
    f = step_features("ego_speed", NORMALISER, xy, heading, velocity, goal)
    np.testing.assert_allclose(f[0], [0.4, 1.0, 0.0, 0.75], atol=1e-6)  # goal 4 m ahead, speed 1.5 m/s
    np.testing.assert_allclose(f[1], [np.hypot(1, 4) / 10, 4 / np.hypot(1, 4), 1 / np.hypot(1, 4), 0.25], atol=1e-6)
    world = step_features("world", NORMALISER, xy, heading, velocity, goal)
    np.testing.assert_allclose(world[0], [0.5, 0.5, 0.5, 0.7], atol=1e-6)
