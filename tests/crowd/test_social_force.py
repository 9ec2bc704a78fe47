"""Social Force Model: visual range, anisotropy, walls, head-on avoidance, parameter checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.errors import ConfigError
from crowd.orca import preferred_velocities
from crowd.social_force import SocialForceModel, SocialForceParams, nearest_visible_points

DT_S = 0.1
P = SocialForceParams()


def push_on_first(model: SocialForceModel, positions, heading_rad: float = 0.0, velocities=None) -> np.ndarray:
    """(2,) interaction force on agent 0 (preferred velocity = current velocity: no drive)."""
    pos = np.asarray(positions, float)
    vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities, float)
    headings = np.full(len(pos), heading_rad)
    return model.forces(pos, vel, headings, vel, np.array([0]))[0]


def test_only_pedestrians_in_the_visual_range_push() -> None:
    model = SocialForceModel()
    ahead = push_on_first(model, [[0, 0], [1.0, 0]])
    expected = P.agent_strength_mps2 * math.exp((P.agent_distance_m - 1.0) / P.agent_range_m)  # w = 1 ahead
    np.testing.assert_allclose(ahead, [-expected, 0.0], atol=1e-12)
    assert np.all(push_on_first(model, [[0, 0], [-1.0, 0]]) == 0), "behind the agent: unseen"
    side = 1.0 * np.array([math.cos(math.radians(70)), math.sin(math.radians(70))])
    assert np.all(push_on_first(model, [[0, 0], side]) == 0), "70 deg off the heading: outside 135 deg"
    assert np.all(push_on_first(model, [[0, 0], [7.5, 0]]) == 0), "beyond 7 m"
    assert np.linalg.norm(push_on_first(model, [[0, 0], [6.9, 0]])) > 0


def test_anisotropy_weights_pedestrians_off_the_heading() -> None:
    model = SocialForceModel()
    at_60 = np.array([math.cos(math.radians(60)), math.sin(math.radians(60))])
    ratio = np.linalg.norm(push_on_first(model, [[0, 0], at_60])) / np.linalg.norm(push_on_first(model, [[0, 0], [1, 0]]))
    assert ratio == pytest.approx(P.agent_anisotropy + (1 - P.agent_anisotropy) * (1 + 0.5) / 2)


def test_anticipation_turns_a_head_on_push_sideways() -> None:
    # The other walks straight at the agent, 0.2 m to its left: the central force points backwards,
    # the predicted closest approach (0.2 m to the left) pushes the agent to its right.
    positions, velocities = [[0, 0], [3.0, 0.2]], [[1.3, 0], [-1.3, 0]]
    central = push_on_first(SocialForceModel(SocialForceParams(anticipation_s=0.0)), positions, 0.0, velocities)
    anticipating = push_on_first(SocialForceModel(), positions, 0.0, velocities)
    assert central[0] < 0 and abs(central[1]) < abs(central[0]) * 0.1
    assert anticipating[1] < 0 and abs(anticipating[1]) > abs(anticipating[0])


def walk(model: SocialForceModel, offset_m: float, steps: int = 120) -> tuple[float, np.ndarray]:
    """Agent (-5, 0) -> (5, 0) at 1.3 m/s; a replayed pedestrian walks (5, offset) -> (-5, offset)."""
    pos = np.array([[-5.0, 0.0], [5.0, offset_m]])
    vel = np.array([[1.3, 0.0], [-1.3, 0.0]])
    heading = np.array([0.0, math.pi])
    goal = np.array([[5.0, 0.0]])
    closest = math.inf
    for _ in range(steps):
        pref = np.vstack([preferred_velocities(pos[:1], goal, 1.3, DT_S), vel[1:]])
        vel = model.step_velocities(pos, vel, heading, pref, 2.0, DT_S, [True, False])
        if np.hypot(*vel[0]) > 0.1:
            heading[0] = math.atan2(vel[0, 1], vel[0, 0])
        pos = pos + vel * DT_S
        closest = min(closest, float(np.hypot(*(pos[0] - pos[1]))))
    return closest, pos[0]


@pytest.mark.parametrize("offset_m", [0.0, 0.1, 0.3])
def test_avoids_a_pedestrian_walking_head_on(offset_m: float) -> None:
    closest, end = walk(SocialForceModel(), offset_m)
    assert closest > 0.5, f"closest approach {closest:.2f} m"
    assert np.hypot(*(end - [5.0, 0.0])) < 0.1, "and still reaches its goal"


def test_plain_central_forces_walk_into_it() -> None:
    """Why the anticipation exists: with Ferrer's values the central ESFM collides head-on."""
    closest, _ = walk(SocialForceModel(SocialForceParams(anticipation_s=0.0)), 0.1)
    assert closest < 0.4


def test_wall_stops_the_agent_before_contact_and_only_when_seen() -> None:
    wall = np.array([[2.0, -2.0], [2.2, -2.0], [2.2, 2.0], [2.0, 2.0]])
    model = SocialForceModel(obstacles=[wall])
    pos, vel = np.array([[0.0, 0.1]]), np.array([[1.3, 0.0]])
    xs = []
    for _ in range(150):
        pref = preferred_velocities(pos, [[4.0, 0.1]], 1.3)
        vel = model.step_velocities(pos, vel, [0.0], pref, 2.0, DT_S)
        pos = pos + vel * DT_S
        xs.append(pos[0, 0])
    assert 2.0 - max(xs) > 0.2, "never closer than a body radius"
    assert np.all(model.forces(np.array([[3.0, 0.0]]), np.zeros((1, 2)), [0.0], np.zeros((1, 2)), np.array([0])) == 0)


def test_a_polygon_pushes_once_at_its_corner() -> None:
    square = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    model = SocialForceModel(obstacles=[square])
    heading = math.radians(45)  # looking at the corner (1, 1) from (0.5, 0.5)
    force = model.forces(np.array([[0.5, 0.5]]), np.zeros((1, 2)), [heading], np.zeros((1, 2)), np.array([0]))[0]
    dist = math.hypot(0.5, 0.5)
    expected = P.obstacle_strength_mps2 * math.exp((P.obstacle_distance_m - dist) / P.obstacle_range_m)
    np.testing.assert_allclose(force, -expected * np.array([1, 1]) / math.sqrt(2), rtol=1e-9)


def test_nearest_visible_point_is_clamped_into_the_view_sector() -> None:
    origin, east = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    a = np.array([[1.0, -5.0], [-1.0, 2.0], [-1.0, -1.0], [0.1, 1.0]])
    b = np.array([[1.0, 5.0], [3.0, 2.0], [-1.0, 1.0], [0.1, 5.0]])
    points, seen = nearest_visible_points(origin, east, a, b, math.radians(67.5), 7.0)
    assert seen[0].tolist() == [True, True, False, False]
    np.testing.assert_allclose(points[0, 0], [1.0, 0.0], atol=1e-12)  # the foot of the perpendicular
    np.testing.assert_allclose(points[0, 1], [2.0 / math.tan(math.radians(67.5)), 2.0], atol=1e-12)  # FOV edge
    _, far = nearest_visible_points(origin, east, np.array([[8.0, -1.0]]), np.array([[8.0, 1.0]]), 1.0, 7.0)
    assert not far.any()


def test_non_reactive_agents_keep_their_preferred_velocity_and_speed_is_capped() -> None:
    model = SocialForceModel()
    pos = np.array([[0.0, 0.0], [0.5, 0.0]])
    pref = np.array([[3.0, 0.0], [-1.0, 0.5]])
    out = model.step_velocities(pos, np.zeros((2, 2)), [0.0, math.pi], pref, 1.0, 1.0, [True, False])
    assert np.hypot(*out[0]) <= 1.0 + 1e-12
    np.testing.assert_array_equal(out[1], pref[1])


@pytest.mark.parametrize(
    "field, value", [("agent_range_m", 0.0), ("agent_anisotropy", 1.5), ("fov_deg", 180.0), ("anticipation_s", -1.0)]
)
def test_bad_parameters_name_the_key(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"sfm.{field}"):
        SocialForceParams(**{field: value})
