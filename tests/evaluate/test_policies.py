"""Every policy, built from its config file, through the real closed loop on a hand-made head-on
encounter (no obstacles)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from evaluate.episodes import run_episode
from evaluate.metrics import ObstacleContact, standard_measures
from evaluate.replay import CrowdReplay
from tests.evaluate.conftest import episodes_of, make_policy, posed, straight_track, tiny_context


def head_on(offset_m: float = 0.0):
    """Pedestrian 1 walks (-5, 0) -> (5, 0) and is evaluated; pedestrian 2 walks straight at it."""
    me = posed(straight_track(1, (-5.0, 0.0), (5.0, 0.0), 1.3))
    other = posed(straight_track(2, (5.0, offset_m), (-5.0, offset_m), 1.3), split="train")
    episode = episodes_of([me, other])[0]
    return episode, CrowdReplay([me, other])


def run(kind: str, rules, offset_m: float = 0.0):
    episode, replay = head_on(offset_m)
    policy = make_policy(kind, tiny_context())
    measures = standard_measures(0.2, rules, (0.5, 0.75, 1.0), (1.0, 0.5, 0.1), ObstacleContact([], 0.2))
    return run_episode(episode, policy, replay, rules, measures), episode


@pytest.mark.parametrize("kind", ["orca", "sfm"])
@pytest.mark.parametrize("offset_m", [0.0, 0.15])
def test_orca_and_sfm_avoid_a_pedestrian_walking_head_on(kind: str, offset_m: float, rules) -> None:
    record, _ = run(kind, rules, offset_m)
    assert record.metrics["min_ped_distance_m"] >= 0.4, record.metrics
    assert record.metrics["collisions"] == 0
    assert record.metrics["success"] == 1.0 and record.end == "arrived"
    assert np.abs(record.positions_m[:, 1]).max() > 0.2, "it stepped aside"


def test_constant_velocity_walks_into_it(rules) -> None:
    record, _ = run("cv", rules)
    assert record.metrics["ped_collisions"] == 1 and record.metrics["collided"] == 1
    assert record.metrics["min_ped_distance_m"] < 0.2  # they cross between two 0.13 m steps
    assert record.metrics["success"] == 1.0, "it does reach the goal, straight through"


def test_ground_truth_replays_the_track_exactly(rules) -> None:
    record, episode = run("gt", rules)
    np.testing.assert_allclose(record.positions_m, episode.gt_positions_m, atol=1e-9)
    assert record.metrics["ade_m"] < 1e-9 and record.metrics["fde_m"] < 1e-9
    assert record.metrics["path_length_ratio"] == pytest.approx(1.0)


def test_speed_cap_applies_to_every_policy_but_the_replay(rules) -> None:
    episode, replay = head_on()
    context = tiny_context("episodes.max_speed_mps=0.4", "planner.enabled=false")
    rules = replace(rules, max_speed_mps=0.4)
    for kind in ("cv", "orca", "sfm"):
        policy = make_policy(kind, context, "episodes.max_speed_mps=0.4")
        record = run_episode(episode, policy, replay, rules, {})
        steps = np.hypot(*np.diff(record.positions_m, axis=0).T)
        assert steps.max() <= 0.04 + 1e-9, kind
        assert record.end == "timeout", "2 x 7.7 s + 5 s is not enough at 0.4 m/s for 10 m"
        assert len(record.positions_m) == episode.max_steps + 1 == 205
    record = run_episode(episode, make_policy("gt", context), replay, rules, {})
    assert np.hypot(*np.diff(record.positions_m, axis=0).T).max() == pytest.approx(10.0 / 77)  # 1.3 m/s


def test_policy_settings_reach_the_policy_typed_from_one_place() -> None:
    """ORCA's and SFM's parameters are the crowd dataclasses' defaults, wired to the camera, bodies and
    speed cap, with the ORCA margin of its config file; a command-line value reaches the policy."""
    from crowd.orca import OrcaParams
    from crowd.social_force import SocialForceParams

    context = tiny_context("camera.hfov_deg=90", "camera.max_range_m=5")
    orca = make_policy("orca", context)
    assert orca._params == replace(OrcaParams(), radius_m=0.2 + 0.05, max_speed_mps=2.0)
    sfm = make_policy("sfm", context, "camera.hfov_deg=90", "camera.max_range_m=5")
    assert sfm._model.params == replace(SocialForceParams(), fov_deg=90.0, view_range_m=5.0)
    changed = make_policy("orca", context, "policies.orca.params.time_horizon_s=5", "policies.orca.radius_margin_m=0")
    assert changed._params == replace(OrcaParams(), time_horizon_s=5.0, radius_m=0.2, max_speed_mps=2.0)
    assert context.planner_cfg.clearance_margin_m == 0.1 and orca.path.reach_m == 0.5
    assert context.planner.clearance_m == pytest.approx(context.body_radius_m + 0.1)


def test_the_composed_config_pickles_for_process_launchers() -> None:
    """Hydra's joblib / submitit launchers pickle the config: the parameter twins must pickle by name."""
    import pickle

    from tests.evaluate.conftest import compose_evaluate

    cfg = compose_evaluate(["policies.sfm.params.agent_range_m=0.8"])
    again = pickle.loads(pickle.dumps(cfg))
    assert again == cfg and again.policies.sfm.params.agent_range_m == 0.8
