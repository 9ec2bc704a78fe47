"""Coordinate features and velocity targets (train.inputs), on hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from common.geometry import distance_walked_m, walking_pace_mps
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


def test_labelled_targets_are_the_label_of_the_frame_or_the_mean_from_it() -> None:
    v = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0], [4.0, 1.0]])
    labels = np.array([[0.0, 1.0], [0.0, 2.0], [1.0, 2.0], [2.0, 2.0]])
    heading = np.zeros(4)
    np.testing.assert_array_equal(velocity_targets("world", v, heading, labels_mps=labels), labels)
    np.testing.assert_allclose(velocity_targets("world", v, heading, steps=2, labels_mps=labels),
                               [[0, 1.5], [0.5, 2], [1.5, 2], [2, 2]])  # fewer at the end
    turned = velocity_targets("ego_pace", v, np.full(4, np.pi / 2), labels_mps=labels)  # facing +y
    np.testing.assert_allclose(turned[0], [1.0, 0.0], atol=1e-6)  # the label is straight ahead


def test_ego_speed_features_give_distance_bearing_and_speed() -> None:
    xy, goal = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 4.0])
    heading, velocity = np.array([np.pi / 2, np.pi / 2]), np.array([[0.0, 1.5], [0.3, 0.4]])
    f = step_features("ego_speed", NORMALISER, xy, heading, velocity, goal)
    np.testing.assert_allclose(f[0], [0.4, 1.0, 0.0, 0.75], atol=1e-6)  # goal 4 m ahead, speed 1.5 m/s
    np.testing.assert_allclose(f[1], [np.hypot(1, 4) / 10, 4 / np.hypot(1, 4), 1 / np.hypot(1, 4), 0.25], atol=1e-6)
    world = step_features("world", NORMALISER, xy, heading, velocity, goal)
    np.testing.assert_allclose(world[0], [0.5, 0.5, 0.5, 0.7], atol=1e-6)


def test_ego_pace_features_keep_the_pace_at_every_step_and_need_it() -> None:
    xy, goal = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 4.0])
    heading, velocity = np.array([np.pi / 2, np.pi / 2]), np.array([[0.0, 1.5], [0.3, 0.4]])
    f = step_features("ego_pace", NORMALISER, xy, heading, velocity, goal, pace_mps=1.2)
    speed = step_features("ego_speed", NORMALISER, xy, heading, velocity, goal)
    np.testing.assert_allclose(f[:, :3], speed[:, :3])  # the goal's distance and bearing, as ego_speed
    np.testing.assert_allclose(f[:, 3], [0.6, 0.6])  # 1.2 m/s / 2 m/s, whatever the current speed
    with pytest.raises(ValueError, match="pace"):
        step_features("ego_pace", NORMALISER, xy, heading, velocity, goal)


def test_the_pace_is_path_length_over_duration_as_the_evaluator_had_it() -> None:
    xy = np.array([[0.0, 0.0], [0.3, 0.4], [0.3, 1.4], [0.3, 1.4]])  # 0.5 + 1 + 0 m in 0.3 s at 10 Hz
    assert walking_pace_mps(xy, 10.0) == pytest.approx(5.0)
    rng = np.random.default_rng(0)
    walk = np.cumsum(rng.normal(0, 0.1, (97, 2)), axis=0)
    old = float(distance_walked_m(walk)[-1]) / ((len(walk) - 1) / 10.0)  # evaluate/episodes.py before it
    assert walking_pace_mps(walk, 10.0) == old  # the same bits: the baselines' preferred speeds do not move
    assert walking_pace_mps(xy[:1], 10.0) == 0.0
