"""Synthetic random-goal agents on the real hotel and eth maps: planning, ORCA, populations, runs."""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from omegaconf import DictConfig, open_dict
from scipy import stats as scipy_stats

from common.errors import ConfigError
from common.paths import resolve_data_root
from common.schemas import to_typed
from crowd import OrcaParams, PathFollower
from factory.check.dataset import check_dataset
from factory.config import SyntheticConfig
from factory.dataset.reader import iter_trajectories
from factory.render.humans import HumansConfig
from factory.run.pipeline import build_population, run_factory
from factory.scene.load import Scene, load_scene
from factory.sources.population import split_of
from factory.stats import min_pair_distance
from factory.synthetic.agents import (
    population_spec,
    scene_planner,
    simulate_scene,
    simulation_seeds,
    synthetic_population,
    walking_obstacles,
)
from factory.synthetic.simulation import CrowdSimulation
from factory.synthetic.spec import SpeedDistribution
from tests.factory.conftest import TINY_CAMERA, compose_factory

CONTACT_SLACK_M = 0.01  # the issue: no two agents closer than 2 radius - 1 cm


def config(scene: str, *overrides: str, agents: str = "synthetic") -> DictConfig:
    """The real composed config; ``agents`` is set after composing (a stray empty conf/agents/
    directory in a checkout makes Hydra read ``agents=...`` as a config-group override)."""
    cfg = compose_factory([f"+scene={scene}", *overrides])
    with open_dict(cfg):
        cfg.agents = agents
    return cfg


def settings(cfg: DictConfig) -> SyntheticConfig:
    return to_typed(SyntheticConfig, cfg.synthetic, "synthetic")


def simulate(cfg: DictConfig, scene: Scene):
    """``simulate_scene`` with the run's settings from a composed config."""
    return simulate_scene(settings(cfg), scene, cfg.rate_hz, cfg.seed)


def population(cfg: DictConfig, scene: Scene):
    """``synthetic_population`` with the run's settings from a composed config."""
    humans = to_typed(HumansConfig, cfg.humans, "humans")
    return synthetic_population(settings(cfg), humans, scene, cfg.rate_hz, cfg.seed, cfg.test_fraction)


@pytest.fixture(scope="module")
def scenes() -> dict[str, Scene]:
    return {name: load_scene(config(name).scene, resolve_data_root(None)) for name in ("hotel", "eth")}


@pytest.fixture(scope="module")
def simulated(scenes):
    """(cfg, records, summary) of 150 agents per scene (default config: 3 lanes of 4 x 12 agents or more)."""
    out = {}
    for name, scene in scenes.items():
        cfg = config(name, "synthetic.trajectories=150")
        out[name] = (cfg, *simulate(cfg, scene))
    return out


def blocked_union(scene: Scene) -> shapely.Geometry:
    return shapely.union_all([shapely.Polygon(p) for p in walking_obstacles(scene)])


def flat(records) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([r.frames for r in records]), np.vstack([r.positions_m for r in records])


@pytest.mark.parametrize("name", ["hotel", "eth"])
def test_agents_reach_their_goals_and_never_enter_obstacles(name: str, scenes, simulated) -> None:
    cfg, records, summary = simulated[name]
    syn = cfg.synthetic
    assert len(records) == syn.trajectories == summary.agents
    reached = [r for r in records if r.outcome == "goal"]
    assert len(reached) >= 0.99 * len(records)
    for r in records:
        assert np.all(np.diff(r.frames) == 1) and len(r.frames) >= 2
        assert np.hypot(*(r.positions_m[0] - r.goal_m)) >= syn.min_start_goal_m
    for r in reached:
        assert np.hypot(*(r.positions_m[-1] - r.goal_m)) <= syn.goal_radius_m
        assert np.hypot(*(r.positions_m[-2] - r.goal_m)) > syn.goal_radius_m, "it stops on arrival"
    _, xy = flat(records)
    clearance = shapely.distance(blocked_union(scenes[name]), shapely.points(xy))
    assert clearance.min() >= syn.orca.radius_m - 1e-3, "bodies never overlap obstacles or boxes"
    xmin, xmax, ymin, ymax = scenes[name].obstacles.bounds_m
    assert xy[:, 0].min() >= xmin and xy[:, 0].max() <= xmax and xy[:, 1].min() >= ymin and xy[:, 1].max() <= ymax


@pytest.mark.parametrize("name", ["hotel", "eth"])
def test_no_two_agents_closer_than_two_radii_minus_a_centimetre(name: str, simulated) -> None:
    cfg, records, summary = simulated[name]
    frames, xy = flat(records)
    closest, contacts = min_pair_distance(frames, xy, 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M)
    assert contacts == 0 and closest >= 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M
    assert closest == pytest.approx(summary.min_agent_distance_m, abs=1e-12), "the simulation measures the same"
    assert closest < 2 * cfg.synthetic.orca.radius_m + 0.05, "agents do meet, so the check means something"


def test_dense_crowd_never_overlaps_thanks_to_the_contact_guard(scenes) -> None:
    # 30 agents at once on the hotel sidewalk: ORCA's infeasible fallback alone lets pairs overlap
    # (0.366 m measured without the guard), the guard holds those steps.
    cfg = config("hotel", "synthetic.trajectories=150", "synthetic.target_agents=30", "synthetic.lanes=1")
    records, summary = simulate(cfg, scenes["hotel"])
    frames, xy = flat(records)
    closest, contacts = min_pair_distance(frames, xy, 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M)
    assert contacts == 0 and summary.held > 0, "the guard was needed, and it held"
    assert sum(r.outcome == "goal" for r in records) >= 0.99 * len(records)


def bare_simulation(scene: Scene, *overrides: str) -> CrowdSimulation:
    cfg = config(scene.name, *overrides)
    syn = settings(cfg)
    rng, noise_seed = simulation_seeds(cfg.seed, scene.name)
    return CrowdSimulation(population_spec(syn, cfg.rate_hz), scene_planner(scene, syn), walking_obstacles(scene),
                           syn.orca, rng, noise_seed)


def test_stuck_agent_replans_from_where_it_is(scenes) -> None:
    sim = bare_simulation(scenes["hotel"], "synthetic.trajectories=1", "synthetic.target_agents=1")
    sim._spawn(0)
    active, goal = sim._active, sim._active.goal[0].copy()
    pushed = np.array([-1.7, -8.9])  # against the bench's west face (x = -1.43)
    active.pos[0] = active.anchor[0] = pushed + [0.1, 0.0]  # it moved 0.1 m in replan_after_s
    sim._replan_stuck(sim.spec.replan_frames - 1)
    assert sim.summary.replans == 0, "not due yet"
    active.pos[0] = pushed
    sim._replan_stuck(sim.spec.replan_frames)
    assert sim.summary.replans == 1
    path = active.followers[0].waypoints_m
    assert np.array_equal(path[0], pushed) and np.array_equal(path[-1], goal)
    assert np.array_equal(active.target_xy[0], path[active.targets[0]])
    assert active.anchor_frame[0] == sim.spec.replan_frames, "the next check is replan_after_s later"


def test_waypoint_is_passed_only_when_the_next_one_is_in_sight(scenes) -> None:
    sim = bare_simulation(scenes["hotel"], "synthetic.trajectories=1", "synthetic.target_agents=1")
    bench = shapely.box(-1.43, -10.14, -0.57, -7.62)  # map.png's bench, world metres
    for after, in_sight in (((0.2, -8.5), False), ((-1.9, -6.5), True)):
        path = np.array([[-2.6, -9.5], [-1.9, -8.5], after, [1.5, -6.0]])
        sim._active = type(sim._active)()
        sim._active.add(0, 0, 0, PathFollower(path, reach_radius_m=0.5), 1.4)
        sim._active.pos[0] = [-1.95, -8.7]  # within reach of waypoint 1
        assert shapely.LineString([sim._active.pos[0], after]).intersects(bench) != in_sight
        heading = sim._advance_targets()[0]
        np.testing.assert_array_equal(heading, path[2] if in_sight else path[1])


def test_population_keeps_the_target_count_and_spawns_apart(scenes, simulated) -> None:
    cfg, records, _ = simulated["hotel"]
    frames, _ = flat(records)
    target = cfg.synthetic.target_agents
    assert np.bincount(frames).max() <= target, "lanes are laid end to end: never more than the target at once"
    cfg = config("hotel", "synthetic.trajectories=80", "synthetic.lanes=1")
    records, _ = simulate(cfg, scenes["hotel"])
    frames, xy = flat(records)
    counts = np.bincount(frames)
    spawning = counts[: max(r.frames[0] for r in records)]
    # Kept full while agents are spawned: a slot freed at one frame is filled at the next.
    assert spawning.max() == target and np.mean(spawning >= target - 1) > 0.95
    for r in records[target:]:  # later spawns: clear of everyone present at that frame
        present = xy[(frames == r.frames[0])]
        gaps = np.hypot(*(present - r.positions_m[0]).T)
        assert np.sort(gaps)[1] >= cfg.synthetic.spawn_separation_m  # [0] is the agent itself
    starts = [r.frames[0] for r in records]
    assert starts == sorted(starts), "ped ids follow the order of appearance"


def test_same_seed_same_tracks_and_the_seed_matters(scenes) -> None:
    runs = [simulate(config("hotel", "synthetic.trajectories=30", f"seed={s}"), scenes["hotel"])[0]
            for s in (3, 3, 4)]
    a, b, c = ([np.vstack([r.positions_m for r in run]) for run in runs])
    assert np.array_equal(a, b)
    assert [r.outcome for r in runs[0]] == [r.outcome for r in runs[1]]
    assert a.shape != c.shape or not np.array_equal(a, c)



def _turn_rates(records, dt_s: float) -> np.ndarray:
    """|heading change| per frame of every agent's velocity, radians (frames at speed > 0.3 m/s)."""
    rates = []
    for r in records:
        v = np.diff(r.positions_m, axis=0) / dt_s
        fast = np.hypot(*v.T) > 0.3
        heading = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
        rates.append(np.abs(np.diff(heading))[fast[1:] & fast[:-1]])
    return np.concatenate(rates)


def test_pushes_turn_walkers_off_their_line_reproducibly_and_safely(scenes) -> None:
    """synthetic.push_every_s: walkers leave their line now and then, the same way for the same seed, and
    still never enter an obstacle or overlap; without it nothing changes (the generator is separate)."""
    plain, plain_summary = simulate(config("hotel", "synthetic.trajectories=60"), scenes["hotel"])
    again, _ = simulate(config("hotel", "synthetic.trajectories=60", "synthetic.push_every_s=0"), scenes["hotel"])
    assert all(np.array_equal(a.positions_m, b.positions_m) for a, b in zip(plain, again)) and plain_summary.pushes == 0
    cfg = config("hotel", "synthetic.trajectories=60", "synthetic.push_every_s=2.0")
    pushed, summary = simulate(cfg, scenes["hotel"])
    repeat, _ = simulate(cfg, scenes["hotel"])
    assert all(np.array_equal(a.positions_m, b.positions_m) for a, b in zip(pushed, repeat))
    agent_s = summary.agent_frames / cfg.rate_hz
    assert 0.5 * agent_s / 2.0 < summary.pushes < 1.5 * agent_s / 2.0, (summary.pushes, agent_s)
    dt_s = 1.0 / cfg.rate_hz
    sharp = np.deg2rad(10.0)  # a push turns by 30-60 degrees over a few frames; ORCA's own turns are gentler
    assert (_turn_rates(pushed, dt_s) > sharp).mean() > 3 * (_turn_rates(plain, dt_s) > sharp).mean()
    assert sum(r.outcome == "goal" for r in pushed) >= 0.95 * len(pushed), "pushed walkers still get home"
    _, xy = flat(pushed)
    assert shapely.distance(blocked_union(scenes["hotel"]), shapely.points(xy)).min() >= cfg.synthetic.orca.radius_m - 1e-3
    frames, _ = flat(pushed)
    assert min_pair_distance(frames, xy, 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M)[1] == 0
    for key, value in (("push_every_s", -1), ("push_duration_s", 0), ("push_angle_deg", 200)):
        with pytest.raises(ConfigError, match=f"synthetic.{key}"):
            simulate(config("hotel", f"synthetic.{key}={value}"), scenes["hotel"])

def test_posed_tracks_are_stored_like_real_ones(scenes) -> None:
    cfg = config("hotel", "synthetic.trajectories=20", "test_fraction=0.3")
    posed = population(cfg, scenes["hotel"])
    assert [p.track.ped_id for p in posed] == list(range(20))
    for p in posed:
        track = p.track
        assert p.key == f"hotel_synthetic_{track.ped_id:06d}" and track.source == "synthetic"
        assert p.split == split_of("hotel", "synthetic", track.ped_id, cfg.seed, cfg.test_fraction)
        assert p.outcome in ("goal", "timeout")
        np.testing.assert_array_equal(track.times_s, track.frames / cfg.rate_hz)
        np.testing.assert_allclose(track.velocities_mps, np.gradient(track.positions_m, 0.1, axis=0))
        speeds = np.hypot(*track.velocities_mps.T)
        assert speeds.max() <= cfg.synthetic.orca.max_speed_mps + 1e-9
    assert {p.split for p in posed} == {"train", "test"}


def test_planner_goes_around_the_hotel_bench_and_the_eth_walls(scenes) -> None:
    cfg = config("hotel")
    clearance = cfg.synthetic.orca.radius_m + cfg.synthetic.planner_clearance_margin_m
    cases = {
        "hotel": ((-3.0, -8.9), (1.5, -8.9)),  # either side of the bench (x [-1.43, -0.57], y [-10.14, -7.62])
        "eth": ((8.0, 3.0), (0.5, -3.0)),  # inside the entrance walls -> round the end of the wall at y ~ -0.8
    }
    for name, (start, goal) in cases.items():
        scene = scenes[name]
        planner = scene_planner(scene, settings(cfg))
        path = planner.plan(np.array(start), np.array(goal))
        line, blocked = shapely.LineString(path), blocked_union(scene)
        assert shapely.LineString([start, goal]).intersects(blocked), f"{name}: the straight line is blocked"
        assert line.distance(blocked) >= clearance - 1e-9, f"{name}: the path keeps the clearance"
        assert len(path) > 2
        rng = np.random.default_rng(0)
        pairs = np.array([planner.sample_start_goal(rng, 5.0) for _ in range(200)]).reshape(-1, 2)
        assert shapely.distance(blocked, shapely.points(pairs)).min() >= clearance, "starts/goals in free space"


def test_mixed_agents_avoid_the_replayed_pedestrians(scenes) -> None:
    cfg = config("hotel", "synthetic.trajectories=100", agents="mixed")
    world, recorded, _ = build_population(cfg, scenes["hotel"])
    synthetic = [p for p in world if p.track.source == "synthetic"]
    real = [p for p in world if p.track.source == "real"]
    assert len(synthetic) == 100 and len(recorded) == len(world) == len(real) + 100
    first, last = min(p.first_frame for p in real), max(p.last_frame for p in real)
    assert all(first <= p.first_frame <= last for p in synthetic), "spawned within the replay"
    limit = 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M
    by_agent, contacts, near = _contacts(synthetic, real, limit)
    assert near > 100, "agents and replayed pedestrians do meet"
    # A replayed pedestrian may walk into an agent (or its track may start next to one), but an
    # agent's own step never brings it into contact.
    assert by_agent == 0 and contacts < 20
    # Blind counterfactual: the same kind of agents simulated without the replay, overlaid on it.
    with open_dict(cfg):
        cfg.agents, cfg.synthetic.lanes = "synthetic", 1
    blind = [_shifted(p, first) for p in population(cfg, scenes["hotel"])]
    assert _contacts(blind, real, limit)[0] > 30, "blind agents walk into them"


def test_a_mixed_selection_says_which_source_it_means(scenes) -> None:
    """Real and synthetic ids overlap: ``select`` applies to each source, ``select.source`` picks one."""

    def chosen(*overrides: str, agents: str = "mixed") -> list[tuple[str, int]]:
        cfg = config("hotel", "synthetic.trajectories=8", *overrides, agents=agents)
        return [(p.track.source, p.track.ped_id) for p in build_population(cfg, scenes["hotel"])[1]]

    everyone = chosen()
    real_ids = [i for s, i in everyone if s == "real"]
    assert [i for s, i in everyone if s == "synthetic"] == list(range(8))
    both = [("real", 1), ("real", 2), ("real", 3), ("synthetic", 1), ("synthetic", 2), ("synthetic", 3)]
    assert chosen("select.ped_ids=[1,2,3]") == both
    assert chosen("select.ped_ids=[1,2,3]", "select.source=synthetic") == [("synthetic", i) for i in (1, 2, 3)]
    assert chosen("select.max_pedestrians=2") == [("real", real_ids[0]), ("real", real_ids[1]), ("synthetic", 0),
                                                  ("synthetic", 1)], "the first 2 of each source, not 2 real ones"
    assert chosen("select.max_pedestrians=2", "select.source=real") == [("real", i) for i in real_ids[:2]]
    assert chosen("select.max_pedestrians=2", agents="real") == [("real", i) for i in real_ids[:2]], "as before"
    with pytest.raises(ConfigError, match=r"config 'select.source': agents=real records real trajectories, not "
                                          r"'synthetic'"):
        chosen("select.source=synthetic", agents="real")
    with pytest.raises(ConfigError, match=r"no usable synthetic trajectory of scene hotel has one of the ids \[99\]"):
        chosen("select.ped_ids=[99]", "select.source=synthetic")


def test_a_mixed_run_with_a_selection_renders_both_sources(tmp_path: Path, caplog) -> None:
    cfg = compose_factory([*TINY_CAMERA, "+scene=hotel", "synthetic.trajectories=4", "select.max_pedestrians=1",
                           f"out_dir={tmp_path / 'mixed'}", "progress=false"])
    with open_dict(cfg):
        cfg.agents = "mixed"
    with caplog.at_level(logging.INFO, logger="factory.run.pipeline"):
        report = run_factory(cfg)
    assert "select: recording 1 real + 1 synthetic trajectories" in caplog.text
    trajectories = list(iter_trajectories(report.out_dir))
    assert sorted(t.meta.source for t in trajectories) == ["real", "synthetic"]
    assert check_dataset(report.out_dir).ok


def _shifted(posed, frames: int):
    return replace(posed, track=replace(posed.track, frames=posed.track.frames + frames))


def _contacts(agents, real, limit_m: float) -> tuple[int, int, int]:
    """(agent, replayed pedestrian, frame)s closer than ``limit_m``: (those where the agent's own
    step from the previous frame reduced the distance, all of them, those within 1 m)."""
    by_agent = contacts = near = 0
    for a in agents:
        for r in real:
            lo, hi = max(a.first_frame, r.first_frame), min(a.last_frame, r.last_frame)
            if lo > hi:
                continue
            mine = a.track.positions_m[lo - a.first_frame: hi - a.first_frame + 1]
            theirs = r.track.positions_m[lo - r.first_frame: hi - r.first_frame + 1]
            gap = np.hypot(*(mine - theirs).T)
            contacts += int((gap < limit_m).sum())
            near += int((gap < 1.0).sum())
            if lo > a.first_frame:  # the agent's previous position, against theirs now
                before = np.hypot(*(a.track.positions_m[lo - a.first_frame - 1: hi - a.first_frame] - theirs).T)
            else:
                before = np.concatenate([[np.inf], np.hypot(*(mine[:-1] - theirs[1:]).T)])
            by_agent += int(((gap < limit_m) & (gap < before - 1e-9)).sum())
    return by_agent, contacts, near


def test_speeds_follow_the_truncated_normal() -> None:
    dist = SpeedDistribution(mean_mps=1.5, std_mps=0.3, min_mps=0.6, max_mps=2.2)
    speeds = dist.sample(np.random.default_rng(0), 20000)
    assert speeds.min() >= 0.6 and speeds.max() <= 2.2
    ref = scipy_stats.truncnorm((0.6 - 1.5) / 0.3, (2.2 - 1.5) / 0.3, loc=1.5, scale=0.3)
    assert scipy_stats.kstest(speeds, ref.cdf).pvalue > 0.01
    np.testing.assert_array_equal(speeds, dist.sample(np.random.default_rng(0), 20000))


def test_orca_node_is_orca_params_and_bad_values_name_their_key(scenes) -> None:
    # OrcaParams holds the defaults; the YAML only ties the radius and the speed limit to other keys.
    assert settings(config("hotel")).orca == replace(OrcaParams(), radius_m=0.2, max_speed_mps=2.2)
    cfg = config("hotel", "humans.body_radius_m=0.25", "synthetic.speed_max_mps=1.9", "synthetic.orca.max_neighbors=3")
    assert settings(cfg).orca == replace(OrcaParams(), radius_m=0.25, max_speed_mps=1.9, max_neighbors=3)
    for override, key in (
        ("synthetic.target_agents=0", "synthetic.target_agents"),
        ("synthetic.orca.time_horizon_s=0", "synthetic.orca.time_horizon_s"),
        ("synthetic.speed_min_mps=2.5", "synthetic.speed_min_mps"),
        ("synthetic.planner_clearance_margin_m=9", "synthetic.planner_clearance_margin_m"),
        ("synthetic.min_start_goal_m=200", "synthetic.min_start_goal_m"),
    ):
        with pytest.raises(ConfigError) as err:
            simulate(config("hotel", "synthetic.trajectories=2", override), scenes["hotel"])
        assert err.value.key == key, (override, str(err.value))


def _digests(out_dir: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out_dir.glob("*.tar"))}


def test_factory_run_renders_synthetic_agents_identically_with_one_or_two_workers(tmp_path: Path) -> None:
    def run(workers: int, out: str):
        cfg = compose_factory([*TINY_CAMERA, "+scene=hotel", "synthetic.trajectories=10", "unit_size=3",
                               f"workers={workers}", f"out_dir={tmp_path / out}", "progress=false"])
        with open_dict(cfg):
            cfg.agents = "synthetic"
        return run_factory(cfg)

    one = run(1, "one")
    assert one.pedestrians == 10 and one.out_dir.name == "one"
    report = check_dataset(one.out_dir)
    assert report.ok, report.text()
    trajectories = list(iter_trajectories(one.out_dir))
    assert {t.meta.source for t in trajectories} == {"synthetic"}
    assert all(t.meta.outcome in ("goal", "timeout") for t in trajectories)
    assert all(t.meta.n_frames == t.depth_mm.shape[0] for t in trajectories)
    two = run(2, "two")
    assert _digests(two.out_dir) == _digests(one.out_dir) and _digests(one.out_dir)


@pytest.mark.slow
def test_three_thousand_eth_agents_meet_the_quality_bar(scenes) -> None:
    """The issue's scale (half of the 6,000): >= 99 % at the goal, no penetration, no contact."""
    cfg = config("eth", "synthetic.trajectories=3000")
    started = time.process_time()
    records, summary = simulate(cfg, scenes["eth"])
    logging.getLogger(__name__).warning("3000 eth agents simulated in %.1f CPU s: %s",
                                        time.process_time() - started, summary.text())
    assert sum(r.outcome == "goal" for r in records) >= 0.99 * 3000
    frames, xy = flat(records)
    limit = 2 * cfg.synthetic.orca.radius_m - CONTACT_SLACK_M
    assert min_pair_distance(frames, xy, limit)[1] == 0
    assert not shapely.intersects_xy(blocked_union(scenes["eth"]), xy[:, 0], xy[:, 1]).any()
