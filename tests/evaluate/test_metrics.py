"""Metric functions and measures on hand-made tracks, against hand-computed values."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from evaluate.metrics import (
    Collisions,
    DisplacementError,
    GoalReaching,
    MinPedestrianDistance,
    ObstacleContact,
    PathLength,
    SocialScore,
    average_displacement_error,
    contact_events,
    displacement_errors,
    episode_social_score,
    nearest_distance,
    path_length,
    path_length_ratio,
    social_costs,
    step_social_cost,
    time_to_goal,
)
from evaluate.contact_sight import ContactSight, bearing_rad
from evaluate.types import CrowdFrame, StepState
from tests.evaluate.conftest import episodes_of, posed, straight_track

RADII, COSTS = (0.5, 0.75, 1.0), (1.0, 0.5, 0.1)  # the paper's personal circles and their costs


def crowd(positions, keys=None, groups=None) -> CrowdFrame:
    xy = np.asarray(positions, float).reshape(-1, 2)
    n = len(xy)
    return CrowdFrame(
        keys=tuple(keys or (f"p{i}" for i in range(n))), positions_m=xy, velocities_mps=np.zeros((n, 2)),
        headings_rad=np.zeros(n), group_ids=np.asarray(groups if groups is not None else [-1] * n, np.int64),
        gait_phase_rad=np.zeros(n), walking=np.zeros(n, bool),
    )


def feed(measure, episode, agent_xy, crowds, heading_rad: float = 0.0):
    measure.reset(episode)
    for k, (xy, c) in enumerate(zip(agent_xy, crowds)):
        measure.update(StepState(k, k * 0.1, np.asarray(xy, float), c, heading_rad))
    return measure.result()


@pytest.fixture
def episode():
    # Pedestrian 1 walks (0, 0) -> (4, 0) at 1 m/s: 41 samples, group 7.
    track = replace(straight_track(1, (0, 0), (4, 0), 1.0), group_id=7)
    return episodes_of([posed(track)])[0]


def test_social_costs_take_the_innermost_circle() -> None:
    d = [0.0, 0.3, 0.49, 0.5, 0.6, 0.74, 0.75, 0.9, 0.99, 1.0, 2.0]
    assert social_costs(d, RADII, COSTS).tolist() == [1, 1, 1, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1, 0, 0]


def test_step_cost_sums_over_pedestrians_present() -> None:
    others = [(0.3, 0.0), (0.0, 0.6), (-0.9, 0.0), (0.0, -3.0)]
    assert step_social_cost((0, 0), others, RADII, COSTS) == pytest.approx(1.0 + 0.5 + 0.1)
    assert step_social_cost((0, 0), np.zeros((0, 2)), RADII, COSTS) == 0.0
    assert step_social_cost((0, 0), others, (0.4, 0.7), (2.0, 1.0)) == pytest.approx(2.0 + 1.0)
    assert episode_social_score([1.6, 0.0, 0.2, 0.2]) == pytest.approx(0.5)


def test_social_score_measure_and_its_group_variant(episode) -> None:
    # Step 0: a group mate at 0.3 m (1) and a stranger at 0.8 m (0.1); step 1: nobody; step 2: stranger at 0.6 m.
    agent = [(0, 0), (0.1, 0), (0.2, 0)]
    crowds = [crowd([(0.3, 0), (0, 0.8)], groups=[7, -1]), crowd([]), crowd([(0.2, 0.6)], groups=[-1])]
    assert feed(SocialScore(RADII, COSTS), episode, agent, crowds) == {"social_score": pytest.approx((1.1 + 0 + 0.5) / 3)}
    assert feed(SocialScore(RADII, COSTS, ignore_group_mates=True), episode, agent, crowds) == {
        "social_score_nogroup": pytest.approx((0.1 + 0.5) / 3)}


def test_contact_events_count_runs_per_key() -> None:
    assert contact_events([{"a"}, {"a"}, set(), {"a"}, {"a", "b"}, {"b"}]) == 3
    assert contact_events([]) == 0


def test_collisions_with_pedestrians_and_obstacles(episode) -> None:
    wall = ObstacleContact([np.array([[1.0, 0.25], [2.0, 0.25], [2.0, 1.0], [1.0, 1.0]])], body_radius_m=0.2)
    # A pedestrian 0.3 m away for steps 1-2 (< 0.4 m: contact), 0.5 m at step 3; the wall is touched
    # (centre 0.15 m below its edge) at steps 3 and 4, not at step 5 (0.25 m).
    agent = [(0, 0), (0.5, 0), (0.6, 0), (1.5, 0.1), (1.6, 0.1), (1.7, 0.0)]
    crowds = [crowd([(0, 2)]), crowd([(0.5, -0.3)]), crowd([(0.6, -0.3)]), crowd([(1.5, -0.4)]), crowd([]),
              crowd([])]
    result = feed(Collisions(0.2, wall), episode, agent, crowds)
    assert result == {"ped_collisions": 1.0, "obstacle_collisions": 1.0, "collisions": 2.0, "collided": 1.0}
    assert wall.touching([[1.5, 0.5], [1.5, 0.06], [1.5, 0.04], [0.5, 0.5]]).tolist() == [True, True, False, False]


def test_contact_sight_tells_contacts_seen_coming_from_ones_met_from_behind_or_out_of_view(episode) -> None:
    """The agent stands at the origin facing +x for 21 steps (dt 0.1 s); "front" walks in from 2.1 m ahead,
    "rear" from 2.1 m behind, "side" appears beside it only 0.5 s before touching, "far" walks in from
    beyond the 7 m range (7.5 m ahead 1 s before). Every one touches (< 0.4 m) at step 20 and is counted once."""
    agent = [(0.0, 0.0)] * 21
    steps = np.arange(21)
    paths = {"front": [(2.1 - 0.1 * k, 0.0) for k in steps], "rear": [(-2.1 + 0.1 * k, 0.0) for k in steps],
             "side": [(0.0, 2.1 - 0.1 * k) for k in steps], "far": [(20.0 - 0.99 * k, 0.3) for k in steps]}
    present = {"front": steps >= 0, "rear": steps >= 0, "side": steps >= 15, "far": steps >= 0}
    for key, path in paths.items():
        crowds = [crowd([path[k]], keys=[key]) if present[key][k] else crowd([]) for k in steps]
        result = feed(ContactSight(0.2, hfov_deg=135.0, max_range_m=7.0), episode, agent, crowds)
        assert result == {"ped_collisions_in_view": float(key == "front"), "ped_collisions_behind": float(key == "rear")}, key
        turned = feed(ContactSight(0.2, hfov_deg=135.0, max_range_m=7.0), episode, agent, crowds, heading_rad=math.pi)
        assert turned["ped_collisions_behind"] == float(key in ("front", "far"))  # facing -x, they come from behind
    assert bearing_rad(np.zeros(2), 0.0, np.array([-1.0, -1e-9])) == pytest.approx(math.pi)
    assert bearing_rad(np.zeros(2), 3.0, np.array([math.cos(-3.0), math.sin(-3.0)])) == pytest.approx(2 * math.pi - 6.0)


def test_displacement_errors_at_the_same_timestamps() -> None:
    agent = [(0, 0), (1, 0), (2, 0)]
    gt = [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert displacement_errors(agent, gt).tolist() == [0.0, 1.0, 2.0]
    assert average_displacement_error(agent, gt) == pytest.approx(1.0)
    assert average_displacement_error(gt, agent) == pytest.approx(1.0)  # only while both exist


def test_path_lengths_time_and_distances() -> None:
    assert path_length([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert path_length_ratio([(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1)]) == pytest.approx(2 / math.sqrt(2))
    assert math.isnan(path_length_ratio([(0, 0), (1, 0)], [(2, 2), (2, 2)]))
    assert time_to_goal([3.0, 2.0, 1.5, 1.0], 0.1, 1.5) == pytest.approx(0.2)
    assert math.isnan(time_to_goal([3.0, 2.0], 0.1, 1.5))
    assert nearest_distance((0, 0), [(3, 4), (0, -2)]) == 2.0
    assert nearest_distance((0, 0), np.zeros((0, 2))) == math.inf


def test_goal_ade_path_and_distance_measures(episode, rules) -> None:
    # The agent walks the GT line 0.3 m to the side and stops 0.5 m short of the goal (4, 0).
    agent = [(0.1 * k, 0.3) for k in range(36)]
    crowds = [crowd([(0.1 * k, 1.3)]) for k in range(36)]
    goal = feed(GoalReaching(1.5), episode, agent, crowds)
    assert goal["success"] == 1.0
    first_in = next(k for k, (x, y) in enumerate(agent) if math.hypot(x - 4, y) <= 1.5)
    assert goal["time_to_goal_s"] == pytest.approx(first_in * 0.1)
    assert goal["fde_m"] == pytest.approx(math.hypot(0.5, 0.3))
    assert goal["duration_s"] == pytest.approx(3.5)
    assert feed(DisplacementError(), episode, agent, crowds)["ade_m"] == pytest.approx(0.3)
    assert feed(MinPedestrianDistance(), episode, agent, crowds)["min_ped_distance_m"] == pytest.approx(1.0)
    whole = feed(PathLength(), episode, agent, crowds)
    assert whole == {"path_length_m": pytest.approx(3.5), "path_length_ratio": pytest.approx(3.5 / 4.0)}
    # With the rules, the reference is the GT up to where it would itself end: within 0.1 m of the
    # goal at x = 3.9 (arrival), or entering the 1.5 m circle at x = 2.5 (end_on_success).
    arrival = replace(rules, arrival_radius_m=0.15)
    assert feed(PathLength(arrival), episode, agent, crowds)["path_length_ratio"] == pytest.approx(3.5 / 3.9)
    ended = feed(PathLength(replace(rules, end_on_success=True)), episode, agent, crowds)
    assert ended["path_length_ratio"] == pytest.approx(3.5 / 2.5)  # the GT enters the 1.5 m circle at x = 2.5


def test_goal_reaching_fails_outside_the_circle(episode) -> None:
    agent = [(0.1 * k, 2.0) for k in range(41)]  # 2 m beside the goal at best
    result = feed(GoalReaching(1.5), episode, agent, [crowd([])] * 41)
    assert result["success"] == 0.0 and math.isnan(result["time_to_goal_s"])
    assert result["closest_goal_m"] == pytest.approx(2.0)
