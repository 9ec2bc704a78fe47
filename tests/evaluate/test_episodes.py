"""Episodes on the real BIWI data of factory datasets: the factory's split, the ground-truth replay, the loop's rules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

from common.paths import cache_dir
from evaluate.datasets import open_datasets
from evaluate.episodes import AGENT_KEY, run_episode
from evaluate.evaluation import prepare_scenes
from evaluate.metrics import ObstacleContact, standard_measures, step_social_cost
from evaluate.policies import Policy
from evaluate.replay import CrowdReplay
from evaluate.types import Observation
from factory.config import HumansConfig
from factory.render.camera import CameraSpec
from factory.render.world import World
from factory.scene.map_urdf import ground_plane_urdf
from factory.sources.population import split_of
from factory.sources.tracks import resample
from tests.evaluate.conftest import episodes_of, make_policy, posed, straight_track, tiny_context

RADII, COSTS = (0.5, 0.75, 1.0), (1.0, 0.5, 0.1)  # the paper's circles (the config's defaults)


@pytest.fixture(scope="module")
def biwi(datasets_root, data_root):
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    cfg = compose_evaluate([*TINY_CAMERA, "episodes.max_episodes=4"], datasets_root)
    datasets = open_datasets(cfg, data_root)
    scenes, _, episodes, skipped = prepare_scenes(cfg, datasets, data_root)
    return cfg, datasets, scenes, episodes, skipped


def test_episodes_are_the_factorys_test_split(biwi, datasets_root, data_root) -> None:
    _, datasets, scenes, episodes, _ = biwi
    assert [e.scene for e in episodes] == ["hotel"] * 4 + ["eth"] * 4
    for e in episodes:
        assert split_of(e.scene, "real", e.ped_id, 0, 0.1) == "test"
        assert np.hypot(*(e.goal_m - e.gt_positions_m[0])) >= 1.5
        assert e.max_steps == math.floor((2 * e.gt_duration_s + 5.0) * 10 + 1e-9)
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    _, _, everyone, skipped = prepare_scenes(compose_evaluate(TINY_CAMERA, datasets_root), datasets, data_root)
    tests = sum(p.split == "test" for s in scenes.values() for p in s.population)
    assert len(everyone) + skipped["near_goal"] == tests == 81  # hotel 43 + eth 38 test pedestrians
    assert len({(e.scene, e.ped_id) for e in everyone}) == len(everyone)


def direct_social_score(scene_tracks, episode, steps: int) -> float:
    """The social score of the recorded walk, from the dataset's own (resampled) tracks."""
    grid = [g for g in (resample(t, 10.0) for t in scene_tracks) if g is not None and g.ped_id != episode.ped_id]
    costs = []
    for k in range(steps):
        frame = episode.first_frame + k
        others = [g.positions_m[frame - g.frames[0]] for g in grid if g.frames[0] <= frame <= g.frames[-1]]
        costs.append(step_social_cost(episode.gt_positions_m[k], np.array(others).reshape(-1, 2), RADII, COSTS))
    return float(np.mean(costs))


@pytest.mark.parametrize("end_on_success", [False, True])
def test_ground_truth_policy_on_real_episodes(biwi, rules, end_on_success: bool) -> None:
    _, datasets, scenes, episodes, _ = biwi
    rules = replace(rules, end_on_success=end_on_success)
    tracks = {d.name: d.scene.tracks.tracks for d in datasets}
    for name, scene in scenes.items():
        context = tiny_context(bounds_m=scene.bounds_m, obstacles=scene.obstacles)
        replay, policy = CrowdReplay(scene.population), make_policy("gt", context)
        for episode in (e for e in episodes if e.scene == name):
            measures = standard_measures(0.2, rules, RADII, COSTS, ObstacleContact(scene.obstacles, 0.2))
            record = run_episode(episode, policy, replay, rules, measures)
            steps = len(record.positions_m)
            assert steps == rules.gt_end_step(episode) + 1
            assert record.metrics["ade_m"] < 1e-9 and record.metrics["success"] == 1.0
            assert record.metrics["path_length_ratio"] == pytest.approx(1.0)
            assert record.metrics["social_score"] == pytest.approx(direct_social_score(tracks[name], episode, steps))
            if not end_on_success:
                assert record.end in ("arrived", "passed") and record.metrics["fde_m"] < 0.35
    assert any(e.group_id >= 0 for e in episodes), "the slice includes group walkers"


def test_end_rules(rules) -> None:
    episode = episodes_of([posed(straight_track(1, (0, 0), (4, 0), 1.0))])[0]
    goal = episode.goal_m
    assert rules.end_reason(episode, 3, goal + [2.0, 0]) is None
    assert rules.end_reason(episode, 3, goal + [0.09, 0]) == "arrived"
    assert rules.end_reason(episode, 3, goal + [0.5, 0], goal + [0.4, 0]) == "passed"
    assert rules.end_reason(episode, 3, goal + [0.4, 0], goal + [0.5, 0]) is None
    assert replace(rules, end_on_success=True).end_reason(episode, 3, goal + [1.4, 0]) == "success"
    assert rules.end_reason(episode, episode.max_steps, goal + [2.0, 0]) == "timeout"
    assert episode.max_steps == 2 * 40 + 50


class LookStraight(Policy):
    """A depth policy that walks along +x and keeps every depth frame it gets."""

    needs_depth = True

    def __init__(self, context) -> None:
        super().__init__("look", context)
        self.frames: list[np.ndarray] = []

    def act(self, obs: Observation) -> np.ndarray:
        self.frames.append(obs.depth_m)
        return np.array([1.0, 0.0])


def test_agent_body_is_in_the_world_hidden_from_its_own_eyes(rules) -> None:
    # The evaluated pedestrian walks +x; a replayed one stands 3 m ahead, facing it.
    me = posed(straight_track(1, (0, 0), (4, 0), 1.0))
    other = posed(straight_track(2, (3.0, 0.0), (3.0, 0.05), 0.01), split="train")
    episode = episodes_of([me, other])[0]
    camera = CameraSpec(width_px=64, height_px=48)
    ground = ground_plane_urdf((-10.0, 10.0, -10.0, 10.0), cache_dir())
    with World(camera, HumansConfig(), ground_urdf=ground, max_humans=3) as world:
        policy = LookStraight(tiny_context())
        record = run_episode(episode, policy, CrowdReplay([me, other]), rules, {}, world, video_every=5)
        first = policy.frames[0]
        # Nothing but the ground and the pedestrian 3 m ahead: the agent's own body never shows.
        above_ground = first < camera.ground_depth_m() - 1e-3
        assert above_ground.any(), "the pedestrian ahead is seen"
        assert first[above_ground].min() > 2.5 and first[above_ground].max() < 3.5
        body = world.body_id(AGENT_KEY)
        (x, y, _), _ = pb.getBasePositionAndOrientation(body, physicsClientId=world.client_id)
        np.testing.assert_allclose([x, y], record.positions_m[-1], atol=1e-6)
        seen_by_other = world.render_depth_m(other.key)
        assert seen_by_other.min() < np.hypot(*(record.positions_m[-1] - [3.0, 0.0])) + 0.5
    assert len(record.video_steps) == len(record.video_depth) > 0 and record.video_depth.dtype == np.uint8
