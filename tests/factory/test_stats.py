"""factory.stats: metric definitions on hand-made data, then the command on real rendered datasets."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from omegaconf import open_dict

from factory.run.pipeline import run_factory
from factory.stats import (
    TrajectorySet,
    compute_stats,
    format_table,
    load_biwi,
    load_dataset,
    main,
    min_cross_distance,
    min_pair_distance,
    path_shape,
    quality_failures,
)
from tests.factory.conftest import TINY_CAMERA, compose_factory
from tests.factory.dataset_fixtures import downgrade_dataset


def render(tmp_path: Path, name: str, *overrides: str, agents: str = "synthetic") -> Path:
    cfg = compose_factory([*TINY_CAMERA, "+scene=hotel", f"out_dir={tmp_path / name}", "progress=false", *overrides])
    with open_dict(cfg):
        cfg.agents = agents  # set after composing: see tests/factory/synthetic/test_synthetic.py::config
    return run_factory(cfg).out_dir


def test_min_pair_distance_pairs_samples_of_the_same_frame_only() -> None:
    frames = np.array([1, 1, 2, 2, 2, 3])
    xy = np.array([[0.0, 0.0], [0.3, 0.4], [5.0, 5.0], [5.0, 6.0], [5.0, 6.2], [0.0, 0.0]])
    # Frame 1: 0.5 apart; frame 2: 1.0, 1.2 and 0.2 apart; frame 3 repeats (0, 0) but alone.
    closest, below = min_pair_distance(frames, xy, below_m=0.6)
    assert closest == pytest.approx(0.2) and below == 2
    assert min_pair_distance(np.array([1, 2]), np.zeros((2, 2)), 0.6) == (None, 0), "different frames"


def test_min_cross_distance_pairs_the_two_sets_at_one_frame() -> None:
    a_frames, a_xy = np.array([1, 2]), np.array([[0.0, 0.0], [0.0, 0.0]])
    b_frames, b_xy = np.array([1, 3, 2]), np.array([[3.0, 4.0], [0.0, 0.1], [0.0, 2.0]])
    assert min_cross_distance(a_frames, a_xy, b_frames, b_xy) == pytest.approx(2.0)
    assert min_cross_distance(a_frames, a_xy, np.array([7]), np.zeros((1, 2))) is None


def test_path_length_and_straightness() -> None:
    l_path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    line = np.array([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0]])
    standing = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.0]])
    lengths, straightness = path_shape([l_path, line, standing])
    np.testing.assert_allclose(lengths, [2.0, 3.0, 0.2])
    np.testing.assert_allclose(straightness[:2], [np.sqrt(2) / 2, 1.0])
    assert np.isnan(straightness[2]), "too short to have a straightness"


def hand_made_set() -> TrajectorySet:
    """Two synthetic walks along x at 1 m/s (10 Hz); the second enters a box at x >= 2 for 5 frames."""
    xs = np.arange(0, 2.5, 0.1)[:25]
    first = np.column_stack([xs, np.zeros(25)])
    second = np.column_stack([xs[:25], np.full(25, 3.0)])
    return TrajectorySet(
        label="hand", source="synthetic",
        frames=np.concatenate([np.arange(25), np.arange(25)]),
        xy_m=np.vstack([first, second]), vel_mps=np.tile([1.0, 0.0], (50, 1)),
        starts=np.array([0, 25, 50]), outcomes=("goal", "timeout"),
        blocked=shapely.box(1.95, 2.5, 3.0, 3.5), radius_m=0.2, standing_speed_mps=0.1, rate_hz=10.0,
    )


def test_compute_stats_on_a_hand_made_set() -> None:
    stats = compute_stats(hand_made_set())
    assert (stats.trajectories, stats.frames, stats.timeouts) == (2, 50, 1)
    assert stats.goal_rate == 0.5
    assert stats.inside_obstacle_frames == 5  # x = 2.0 .. 2.4 inside the box's x >= 1.95
    assert stats.body_overlap_frames == 7  # also x = 1.8, 1.9 (closer than 0.19 m)
    assert stats.min_obstacle_clearance_m == 0.0
    assert stats.min_pair_distance_m == pytest.approx(3.0) and stats.close_pair_frames == 0
    assert stats.speed_median_mps == pytest.approx(1.0) and stats.standing_share == 0.0
    assert stats.walker_speed_median_mps == pytest.approx(1.0)
    assert stats.path_median_m == pytest.approx(2.4) and stats.straightness_median == pytest.approx(1.0)
    assert stats.duration_median_s == pytest.approx(2.4)
    failures = quality_failures("hand", stats)
    assert any("reached the goal" in f for f in failures) and any("inside an obstacle" in f for f in failures)
    table = format_table({"hand": stats})
    assert "hand" in table and "reached goal" in table and "50.00%" in table
    assert table.splitlines()[10].split()[-1] == "-", "no other source: a dash"


@pytest.fixture(scope="module")
def synthetic_dataset(tmp_path_factory) -> Path:
    return render(tmp_path_factory.mktemp("stats"), "syn", "synthetic.trajectories=12", "unit_size=4")


def test_command_reports_a_rendered_synthetic_dataset_and_passes_the_bar(
    synthetic_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "stats.json"
    assert main([str(synthetic_dataset), "--biwi", "hotel", "--check", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "syn [synthetic]" in text and "biwi hotel (raw)" in text and "quality bar met" in text
    numbers = json.loads(out.read_text())
    syn = numbers["syn [synthetic]"]
    assert syn["trajectories"] == 12 and syn["goal_rate"] == 1.0 and syn["inside_obstacle_frames"] == 0
    assert syn["min_pair_distance_m"] >= 0.39
    assert numbers["biwi hotel (raw)"]["goal_rate"] is None
    (tset,) = load_dataset(synthetic_dataset)
    assert tset.source == "synthetic" and len(tset.outcomes) == 12 and len(tset.xy_m) == syn["frames"]


def test_check_fails_when_agents_time_out(tmp_path, capsys) -> None:
    dataset = render(tmp_path, "timeouts", "synthetic.trajectories=6", "synthetic.timeout_s=2.0")
    assert main([str(dataset), "--check"]) == 1
    assert "FAIL timeouts [synthetic]" in capsys.readouterr().out


def test_real_dataset_stats_read_the_same_tracks_as_the_raw_data(tmp_path) -> None:
    dataset = render(tmp_path, "real", "select.max_pedestrians=4", agents="real")
    (real,) = load_dataset(dataset)
    raw = load_biwi("hotel")
    n = len(real.xy_m)
    np.testing.assert_array_equal(real.xy_m, raw.xy_m[:n], "same tracks, same resampling, same order")
    np.testing.assert_array_equal(real.frames, raw.frames[:n])
    stats = compute_stats(raw)
    assert 1.3 <= stats.speed_median_mps <= 1.6, "BIWI walking speeds are about 1.4 m/s"
    assert stats.goal_rate is None and stats.trajectories == 389  # 390 in obsmat, one has a single row


def test_bad_input_exits_2(tmp_path, capsys) -> None:
    assert main([str(tmp_path)]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([])


def test_a_schema_1_dataset_gives_the_same_statistics(tmp_path) -> None:
    """A dataset written before sample schema 2 (``depth.png``) reads the same trajectories."""
    dataset = render(tmp_path, "real", "select.max_pedestrians=3", agents="real")
    old = downgrade_dataset(Path(shutil.copytree(dataset, tmp_path / "old")))
    (new_set,), (old_set,) = load_dataset(dataset), load_dataset(old)
    np.testing.assert_array_equal(old_set.xy_m, new_set.xy_m)
    assert compute_stats(old_set) == compute_stats(new_set)
