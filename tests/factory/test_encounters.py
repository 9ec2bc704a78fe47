"""factory.encounters: the nearest person in view and the walker's next moves, on a hand-made world, then the
command on a rendered dataset."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from factory.encounters import encounter_groups, main, nearest_in_view
from factory.render.humans import HumansConfig
from factory.sources.population import PosedTrack, pose_track
from factory.sources.tracks import Track
from tests.factory.test_stats import render

RATE_HZ = 10.0


def posed(key: str, xy: np.ndarray, vel: np.ndarray, split: str = "train") -> PosedTrack:
    frames = np.arange(len(xy))
    track = Track(ped_id=len(key), times_s=frames / RATE_HZ, positions_m=xy, velocities_mps=vel, goal_m=xy[-1],
                  frames=frames)
    return pose_track(key, track, HumansConfig(), split)


def test_nearest_in_view_skips_people_behind_beside_and_out_of_range() -> None:
    others = np.array([[-0.5, 0.0], [0.0, 0.8], [3.0, 1.0], [1.5, -1.0], [8.0, 0.0]])
    half_fov = math.radians(135.0) / 2
    assert nearest_in_view(np.zeros(2), 0.0, others, half_fov, 7.0) == 3  # 1.8 m at 34 deg; behind and 90 deg skipped
    assert nearest_in_view(np.zeros(2), math.pi, others, half_fov, 7.0) == 0
    assert nearest_in_view(np.zeros(2), 0.0, others[[1, 4]], half_fov, 7.0) == -1
    assert nearest_in_view(np.zeros(2), 0.0, np.zeros((0, 2)), half_fov, 7.0) == -1


def test_groups_of_a_walker_slowing_before_a_standing_person() -> None:
    # The walker goes +x at 1 m/s for frames 0-13 and 0.5 m/s from 14 on; a person stands at x = 2.57 m ahead of
    # it and another 1 m behind its start (nearer at first, never in view). Distances ahead: 2.57 - 0.1 t to
    # frame 14, then 0.05 m less per frame: frames 0-5 in 2-4 m, 6-17 in 1-2 m, 18-19 in 0-1 m (frames 20-29
    # have no frame a second later).
    speed = np.where(np.arange(30) < 14, 1.0, 0.5)
    x = np.concatenate([[0.0], np.cumsum(speed[:-1]) / RATE_HZ])
    walker = posed("walker", np.column_stack([x, np.zeros(30)]), np.column_stack([speed, np.zeros(30)]))
    ahead = posed("ahead", np.tile([2.57, 0.0], (30, 1)), np.zeros((30, 2)))
    behind = posed("behind", np.tile([-1.0, 0.0], (30, 1)), np.zeros((30, 2)))
    result = encounter_groups([walker, ahead, behind], [walker], RATE_HZ, 135.0, 7.0)
    assert (result.trajectories, result.frames, result.skipped_frames) == (1, 20, 10)
    groups = {(g.band, g.nearest): g for g in result.groups}
    assert {k: g.frames for k, g in groups.items()} == {
        ("0-1 m", "any"): 2, ("0-1 m", "closing"): 2, ("1-2 m", "any"): 12, ("1-2 m", "closing"): 12,
        ("2-4 m", "any"): 6, ("2-4 m", "closing"): 6, ("4-7 m", "any"): 0, ("4-7 m", "closing"): 0,
        ("none in view", "any"): 0,
    }
    near, mid, far = groups[("0-1 m", "any")], groups[("1-2 m", "any")], groups[("2-4 m", "any")]
    assert near.speed_change_step_mps == 0.0 and near.speed_change_1s_mps == 0.0
    assert mid.speed_change_step_mps == pytest.approx(-0.5 / 12)  # the slowing step is frame 13's
    assert mid.speed_change_1s_mps == pytest.approx(-0.5 * 8 / 12)  # frames 6-13 are slower a second later
    assert far.speed_change_1s_mps == pytest.approx(-0.5 * 2 / 6)  # frames 4 and 5
    assert mid.turn_1s_deg == 0.0 and math.isnan(groups[("4-7 m", "any")].speed_change_step_mps)  # no frames


def test_someone_walking_alongside_is_not_closing_and_test_split_walkers_are_left_out() -> None:
    walk = np.column_stack([np.arange(20) / RATE_HZ, np.zeros(20)])
    vel = np.tile([1.0, 0.0], (20, 1))
    walker, mate = posed("walker", walk, vel), posed("mate", walk + [0.5, 0.3], vel)
    held_out = posed("held_out", walk + [0.0, 3.0], vel, split="test")
    result = encounter_groups([walker, mate, held_out], [walker, held_out], RATE_HZ, 135.0, 7.0)
    groups = {(g.band, g.nearest): g.frames for g in result.groups}
    assert result.trajectories == 1 and groups[("0-1 m", "any")] == 10 and groups[("0-1 m", "closing")] == 0


def test_command_on_a_rendered_real_dataset(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    dataset = render(tmp_path, "real", "select.max_pedestrians=6", agents="real")
    out = tmp_path / "encounters.json"
    assert main([str(dataset), "--split", "train", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "real" in text and "none in view" in text
    (numbers,) = json.loads(out.read_text())
    assert numbers["dataset"] == "real" and 1 <= numbers["trajectories"] <= 6
    counted = sum(g["frames"] for g in numbers["groups"] if g["nearest"] == "any")
    assert counted == numbers["frames"] > 0
    assert main([str(tmp_path / "missing")]) == 2
    assert "error:" in capsys.readouterr().err
    manifest = json.loads((dataset / "manifest.json").read_text())
    del manifest["config"]["rate_hz"]
    (dataset / "manifest.json").write_text(json.dumps(manifest))
    assert main([str(dataset)]) == 2
    assert "manifest.json: config does not describe a dataset this code can read ('no config.rate_hz')" in \
        capsys.readouterr().err
