"""``python -m evaluate.rollouts``: ORCA's closed-loop episodes on the tiny datasets, recorded as a dataset the
factory's checks pass, that holds exactly the evaluator's ORCA runs, whatever the worker count, and that the
trainer fine-tunes on; labelled by another policy (DAgger) or by the noisy driver's clean choice (DART)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from common.errors import ConfigError, FactoryError
from common.paths import compose_config
from evaluate.config import register_configs
from evaluate.driver_noise import DriverNoise
from evaluate.episodes import cap_speed
from evaluate.evaluation import run_evaluation
from evaluate.rollouts import record_rollouts
from factory.check.dataset import check_dataset
from factory.dataset.reader import iter_trajectories
from tests.evaluate.conftest import TINY_CAMERA

EPISODES = 3


def compose_rollouts(root: Path, out_root: Path, *overrides: str):
    register_configs()
    return compose_config("rollouts", [*TINY_CAMERA, f"datasets.root={root}", "datasets.names=[hotel-real]",
                                       f"episodes.max_episodes={EPISODES}", f"rollouts.out_root={out_root}",
                                       "rollouts.unit_episodes=2", "progress=false", *overrides])


@pytest.fixture(scope="module")
def recorded(datasets_root, tmp_path_factory) -> Path:
    out_root = tmp_path_factory.mktemp("rollouts")
    (report,) = record_rollouts(compose_rollouts(datasets_root, out_root))
    assert report.state == "written" and report.episodes == EPISODES
    return report.out_dir


def test_rollouts_pass_the_factory_checks_and_describe_themselves(recorded: Path) -> None:
    assert recorded.name == "hotel-real-orca-train"
    report = check_dataset(recorded)
    assert report.ok, report.text()
    manifest = json.loads((recorded / "manifest.json").read_text())
    assert manifest["config"]["scene"]["name"] == "hotel"
    assert manifest["config"]["rollouts"]["policy"] == "orca"
    assert manifest["config"]["rollouts"]["episodes"]["split"] == "train"
    assert set(manifest["totals"]["by_source"]) == {"synthetic"} and set(manifest["totals"]["by_split"]) == {"train"}
    assert sum(v for k, v in manifest["warnings"].items() if k.startswith("episodes_ended_")) == EPISODES


def test_rollouts_hold_the_evaluators_orca_episodes(recorded: Path, datasets_root: Path, evaluate_cfg,
                                                    tmp_path: Path) -> None:
    cfg = evaluate_cfg("policies=[orca]", "datasets.names=[hotel-real]", "episodes.split=train",
                       f"episodes.max_episodes={EPISODES}", "report.videos=0", "report.plots=false")
    result = run_evaluation(cfg, tmp_path / "report")
    trajectories = {t.meta.ped_id: t for t in iter_trajectories(recorded)}
    assert sorted(trajectories) == sorted(e.ped_id for e in result.episodes)
    for episode, record in zip(result.episodes, result.records):
        traj = trajectories[episode.ped_id]
        meta = traj.meta
        np.testing.assert_array_equal(np.stack([meta.x_m, meta.y_m], axis=1), record.positions_m)
        np.testing.assert_array_equal(meta.heading_rad, record.headings_rad)
        np.testing.assert_allclose(meta.goal_m, episode.goal_m)
        assert meta.frame[0] == episode.first_frame and meta.source == "synthetic" and meta.split == "train"
        assert meta.outcome == ("goal" if record.end in ("success", "arrived", "passed") else "timeout")
        # the velocities are the factory's convention (np.gradient of the positions), not the raw steps
        np.testing.assert_allclose(meta.vx_mps, np.gradient(meta.x_m, 0.1), atol=1e-12)
        assert traj.depth_mm.shape == (meta.n_frames, 48, 64)
        assert traj.depth_mm.min() < 7000  # something is seen in every episode (the ground, at least)


def test_two_workers_write_the_same_bytes_and_the_same_command_is_complete(recorded: Path, datasets_root: Path,
                                                                           tmp_path: Path) -> None:
    (again,) = record_rollouts(compose_rollouts(datasets_root, tmp_path, "workers=2"))
    for path in sorted(recorded.iterdir()):
        assert path.read_bytes() == (again.out_dir / path.name).read_bytes(), path.name
    (done,) = record_rollouts(compose_rollouts(datasets_root, tmp_path, "workers=2"))
    assert done.state == "already complete" and done.episodes == EPISODES
    with pytest.raises(FactoryError, match="episodes.max_episodes"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path, "episodes.max_episodes=2"))


def test_bad_settings_name_their_key(datasets_root: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="rollouts.unit_episodes"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path, "rollouts.unit_episodes=0"))
    with pytest.raises(ConfigError, match="policies"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path, "policies=[orca,cv]"))
    assert not any(tmp_path.iterdir())  # nothing written


def test_the_trainer_fine_tunes_on_an_expert_and_a_labelled_rollout_together(recorded: Path, datasets_root: Path,
                                                                             tmp_path: Path) -> None:
    """A DAgger stage: ORCA's episodes plus cv's labelled by ORCA (ids offset, as a stage's keys must be unique)."""
    from tests.train.conftest import TINY_TRAIN, compose_train
    from train.trainer import train

    (labelled,) = record_rollouts(compose_rollouts(datasets_root, recorded.parent, "policies=[cv,orca]",
                                                   "rollouts.label_policy=orca", "rollouts.id_offset=10000"))
    cfg = compose_train([*TINY_TRAIN, f"data.root={recorded.parent}", "stages.pretrain.enabled=false",
                         f"stages.finetune.datasets=[{recorded.name},{labelled.out_dir.name}]",
                         "stages.finetune.source=synthetic", f"out_dir={tmp_path / 'run'}", "data.val_fraction=0.34"])
    report = train(copy.deepcopy(cfg))
    assert report.stages["finetune"]["status"] == "done" and report.policy_path.is_file()


def test_a_label_policy_labels_the_drivers_states(datasets_root: Path, evaluate_cfg, tmp_path: Path) -> None:
    """Constant velocity drives, ORCA labels: the positions are cv's, the targets ORCA's answers there."""
    (report,) = record_rollouts(compose_rollouts(datasets_root, tmp_path, "policies=[cv,orca]",
                                                 "rollouts.label_policy=orca", "rollouts.id_offset=10000"))
    assert report.out_dir.name == "hotel-real-cv-orca-train"
    assert check_dataset(report.out_dir).ok
    cfg = evaluate_cfg("policies=[cv]", "datasets.names=[hotel-real]", "episodes.split=train",
                       f"episodes.max_episodes={EPISODES}", "report.videos=0", "report.plots=false")
    result = run_evaluation(cfg, tmp_path / "report")
    by_ped = {t.meta.ped_id - 10000: t.meta for t in iter_trajectories(report.out_dir)}
    differs = 0
    for episode, record in zip(result.episodes, result.records):
        meta = by_ped[episode.ped_id]
        np.testing.assert_array_equal(np.stack([meta.x_m, meta.y_m], axis=1), record.positions_m)
        labels = meta.labels_mps
        assert labels.shape == (meta.n_frames, 2) and np.all(np.hypot(*labels.T) <= 2.0 + 1e-9)
        steps = np.diff(record.positions_m, axis=0) / 0.1  # what cv did at each step
        differs += int(np.any(np.abs(labels[:-1] - steps) > 1e-6))
    assert differs > 0  # ORCA's answers are not cv's steps (it follows its grid path, avoids)
    manifest = json.loads((report.out_dir / "manifest.json").read_text())
    assert manifest["config"]["rollouts"]["label_policy"] == "orca"
    with pytest.raises(ConfigError, match="rollouts.label_policy"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path, "rollouts.label_policy=sfm"))
    with pytest.raises(ConfigError, match="rollouts.id_offset"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path, "rollouts.id_offset=-1"))


def test_driver_noise_pushes_the_driver_and_its_clean_choice_is_the_label(datasets_root: Path, evaluate_cfg,
                                                                           recorded: Path, tmp_path: Path) -> None:
    """DART: ORCA drives with noise; every executed step is its labelled choice plus the episode's noise, capped."""
    noisy = ("rollouts.driver_noise.std_mps=0.3", "rollouts.driver_noise.correlation_s=1.0")
    (report,) = record_rollouts(compose_rollouts(datasets_root, tmp_path / "one", *noisy))
    assert report.out_dir.name == "hotel-real-orca-noise0.3-train"
    assert check_dataset(report.out_dir).ok
    (two,) = record_rollouts(compose_rollouts(datasets_root, tmp_path / "two", *noisy, "workers=2"))
    for path in sorted(report.out_dir.iterdir()):
        assert path.read_bytes() == (two.out_dir / path.name).read_bytes(), path.name
    cfg = evaluate_cfg("policies=[orca]", "datasets.names=[hotel-real]", "episodes.split=train",
                       f"episodes.max_episodes={EPISODES}", "report.videos=0", "report.plots=false")
    episodes = {e.ped_id: e for e in run_evaluation(cfg, tmp_path / "report").episodes}
    clean = {t.meta.ped_id: t.meta for t in iter_trajectories(recorded)}
    for traj in iter_trajectories(report.out_dir):
        meta = traj.meta
        positions = np.stack([meta.x_m, meta.y_m], axis=1)
        orca = np.stack([clean[meta.ped_id].x_m, clean[meta.ped_id].y_m], axis=1)
        assert len(orca) != len(positions) or not np.allclose(positions, orca)  # pushed off ORCA's own path
        noise = DriverNoise(0.3, 1.0, 0).process(episodes[meta.ped_id].key, 0.1)
        executed = np.stack([cap_speed(label + noise.sample(), 2.0) for label in meta.labels_mps[:-1]])
        np.testing.assert_allclose(np.diff(positions, axis=0) / 0.1, executed, atol=1e-9)
    manifest = json.loads((report.out_dir / "manifest.json").read_text())
    assert manifest["config"]["rollouts"]["driver_noise"] == {"std_mps": 0.3, "correlation_s": 1.0, "seed": 0}
    assert "driver_noise" not in json.loads((recorded / "manifest.json").read_text())["config"]["rollouts"]
    with pytest.raises(ConfigError, match="rollouts.driver_noise.std_mps"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path / "bad", "rollouts.driver_noise.std_mps=-0.1"))
    with pytest.raises(ConfigError, match="rollouts.driver_noise.correlation_s"):
        record_rollouts(compose_rollouts(datasets_root, tmp_path / "bad", *noisy[:1],
                                         "rollouts.driver_noise.correlation_s=nan"))
    assert not (tmp_path / "bad").exists()
