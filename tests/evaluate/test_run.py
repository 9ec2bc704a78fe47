"""Tiny end-to-end evaluations of real factory datasets (BIWI) producing the report files."""

from __future__ import annotations

import csv
import logging
from pathlib import Path

import pytest
from hydra.errors import MissingConfigException

from common.errors import ConfigError, InputFileError
from evaluate.config import checkpoints
from evaluate.evaluation import policy_entries, run_evaluation


def tiny_checkpoint(path: Path, width_px: int = 64, height_px: int = 48, frames: int = 3, seen=(),
                    coordinates: str = "world") -> Path:
    """An untrained DeepSocNav checkpoint in the trainer's format (random weights, tiny network) that
    records ``seen`` as the datasets it trained on (None: a version-1 file, unknown)."""
    import torch

    from train.checkpoint import Checkpoint, PolicyInputs, save_checkpoint
    from train.inputs import PositionNormaliser
    from train.model import DeepSocNav, ModelSpec

    torch.manual_seed(0)
    spec = ModelSpec(
        frames=frames, in_height_px=height_px // 2, in_width_px=width_px // 2, conv_channels=(4, 8),
        conv_kernels=(3, 3), conv_strides=(2, 2), pool_grid=(2, 2), frame_mlp=(16,), pos_mlp=(8, 8),
        lstm_hidden=16, lstm_layers=1, velocity_mlp=(8,), depth_head=False, decoder_channels=(4,), frame_activation="relu",
        pos_goal_history="all",
    )
    inputs = PolicyInputs(frames=frames, input_height_px=spec.in_height_px, input_width_px=spec.in_width_px,
                          native_height_px=height_px, native_width_px=width_px, max_range_m=7.0, pool="mean",
                          pad_start=True, coordinates=coordinates)
    save_checkpoint(path, Checkpoint(model_spec=spec, model=DeepSocNav(spec).state_dict(), inputs=inputs,
                                     normaliser=PositionNormaliser(-12.0, 16.0, -12.0, 22.0), config={}, manifests={},
                                     seen=seen))
    return path


def trained_on(dataset: Path, stage: str = "finetune", split: str = "train", split_seed: int = 0):
    """What a checkpoint records of training on ``dataset`` (as ``train.setup.RunData.seen`` builds it)."""
    from common.hashing import sha256_file
    from train.checkpoint import SeenDataset

    return SeenDataset(stage=stage, location=str(dataset), manifest_sha256=sha256_file(dataset / "manifest.json"),
                       split=split, split_seed=split_seed, test_fraction=0.1, scenes=(dataset.name.split("-")[0],))


@pytest.fixture(scope="module")
def hotel_report(tmp_path_factory, datasets_root) -> tuple:
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    out = tmp_path_factory.mktemp("eval") / "report"
    cfg = compose_evaluate([*TINY_CAMERA, "progress=false", "datasets.names=[hotel-real]", "episodes.max_episodes=2",
                            "policies=[cv,sfm,gt,orca]", "report.videos=1", "report.video_every=5"], datasets_root)
    return run_evaluation(cfg, out), out


def test_report_directory_has_every_file(hotel_report) -> None:
    result, out = hotel_report
    for name in ("report.md", "report.html", "episodes.csv", "config.yaml", "plots/trajectories_hotel.png",
                 "plots/metrics.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    gifs = sorted(p.name for p in (out / "videos").glob("*.gif"))
    assert gifs == [f"hotel_{result.episodes[0].ped_id:04d}_{k}.gif" for k in ("cv", "gt", "orca", "sfm")]
    assert all(path.is_file() for path in result.files)


def test_tables_episodes_and_paper_numbers(hotel_report) -> None:
    result, out = hotel_report
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 2 * 4 and [r["policy"] for r in rows[::2]] == ["gt", "orca", "sfm", "cv"]
    gt = [r for r in rows if r["policy"] == "gt"]
    assert all(float(r["ade_m"]) < 1e-9 and float(r["success"]) == 1.0 for r in gt)
    md = (out / "report.md").read_text()
    for paper_value in ("0.034", "0.067", "0.054", "0.037", "0.43"):  # GT/RVO/SFM social, SFM coll., NaviGAN
        assert paper_value in md
    assert "Ablations" not in md, "one policy per kind: no ablation table"
    assert "<table>" in (out / "report.html").read_text()
    assert result.summary["gt"]["episodes"] == 2 and result.summary["gt"]["ade_m"] < 1e-9
    assert "cv has no paper row" in md and "test split of hotel (" in md


def test_definitions_follow_the_configured_circles_bodies_and_goal(evaluate_cfg, tmp_path) -> None:
    cfg = evaluate_cfg("datasets.names=[eth-real]", "policies=[gt]", "episodes.max_episodes=1", "report.videos=0",
                       "report.plots=false", "metrics.social_radii_m=[0.4,0.8]", "metrics.social_costs=[2.0,1.0]",
                       "episodes.success_radius_m=1.2")
    run_evaluation(cfg, tmp_path)
    md, page = (tmp_path / "report.md").read_text(), (tmp_path / "report.html").read_text()
    assert "costs 2 / 1 when the agent is\n  within 0.4 / 0.8 m" in md and "0.5 / 0.75" not in md
    assert "within 1.2 m (the success radius)" in md and "centre distance &lt; 0.4 m, twice the body radius" in page


def test_a_policy_is_one_module_and_one_config_file(evaluate_cfg, tmp_path, monkeypatch) -> None:
    """A policy nothing else names: its module and its YAML (in a search path) are all it takes."""
    (tmp_path / "conf" / "policies").mkdir(parents=True)
    (tmp_path / "conf" / "policies" / "still.yaml").write_text(
        "# @package policies.still\ndefaults:\n  - /policy_schema/base@_here_\n  - _self_\n"
        "_target_: still_policy.StandStill\n_partial_: true\norder: 15\npaper: null\n")
    (tmp_path / "still_policy.py").write_text(
        "import numpy as np\nfrom evaluate.policies import Policy\n\n\nclass StandStill(Policy):\n"
        "    def act(self, obs):\n        return np.zeros(2)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = evaluate_cfg(f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "policies=[cv,still,gt]",
                       "datasets.names=[hotel-real]", "episodes.max_episodes=1", "episodes.time_limit_factor=0.1",
                       "report.videos=0", "report.plots=false")
    result = run_evaluation(cfg, tmp_path / "report")
    assert list(result.summary) == ["gt", "still", "cv"]  # sorted by each config's order
    still = next(r for r in result.records if r.policy == "still")
    assert still.end == "timeout" and still.metrics["path_length_m"] == 0.0


def test_deepsocnav_checkpoints_make_an_ablation_table(evaluate_cfg, datasets_root, tmp_path, caplog) -> None:
    # `full` trained on the train split of both datasets (allowed: the test split is evaluated);
    # `noAux` is a version-1 file that does not say what it trained on (evaluated, with a warning).
    seen = (trained_on(datasets_root / "hotel-real", "pretrain"), trained_on(datasets_root / "eth-real"))
    full = tiny_checkpoint(tmp_path / "experiment=full" / "checkpoints" / "policy.pt", seen=seen)
    no_aux = tiny_checkpoint(tmp_path / "experiment=noAux" / "checkpoints" / "policy.pt", seen=None)
    cfg = evaluate_cfg("datasets.names=[eth-real]", "episodes.max_episodes=1", "episodes.time_limit_factor=0.2",
                       "episodes.time_limit_extra_s=1.0", "policies=[deepsocnav,gt]", f"checkpoint=['{full}','{no_aux}']",
                       "report.videos=0", "report.plots=false")
    assert [e.label for e in policy_entries(cfg)] == ["gt", "deepsocnav[full]", "deepsocnav[noAux]"]
    with caplog.at_level(logging.WARNING, logger="evaluate.datasets"):
        result = run_evaluation(cfg, tmp_path / "report")
    warned = [r.getMessage() for r in caplog.records if r.name == "evaluate.datasets"]
    assert len(warned) == 1 and str(no_aux) in warned[0] and "does not record what it trained on" in warned[0]
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Ablations" in md and "0.042" in md  # the paper's noAux social score beside ours
    pairwise = md.split("## Ablations: pairwise differences")[1].split("\n\n")[1]
    assert "| Collisions / episode | deepsocnav[full] − deepsocnav[noAux] | " in pairwise
    assert "gt" not in pairwise, "the checkpoints among themselves; the baselines are in 'Difference to ...'"
    for label in ("deepsocnav[full]", "deepsocnav[noAux]"):
        record = next(r for r in result.records if r.policy == label)
        assert len(record.positions_m) > 1 and record.end in ("timeout", "arrived", "passed")


def test_an_ego_pace_checkpoint_is_given_the_pace_the_baselines_get(evaluate_cfg, tmp_path, monkeypatch) -> None:
    from train.policy import DeepSocNavPolicy

    paces: list[float] = []
    step = DeepSocNavPolicy.step
    monkeypatch.setattr(DeepSocNavPolicy, "step", lambda self, *a, **k: paces.append(a[5]) or step(self, *a, **k))
    paced = tiny_checkpoint(tmp_path / "egoPace" / "checkpoints" / "policy.pt", coordinates="ego_pace")
    cfg = evaluate_cfg("datasets.names=[eth-real]", "episodes.max_episodes=1", "episodes.time_limit_factor=0.2",
                       "policies=[deepsocnav]", f"checkpoint={paced}", "report.videos=0", "report.plots=false")
    result = run_evaluation(cfg, tmp_path / "report")
    assert len(result.records) == 1 and len(paces) == len(result.records[0].positions_m) - 1 > 0
    assert set(paces) == {result.episodes[0].preferred_speed_mps}  # cv's, ORCA's and SFM's speed


def test_a_multirun_dir_stands_for_its_policy_checkpoints(evaluate_cfg, tmp_path) -> None:
    sweep = tmp_path / "multirun"
    for job in ("experiment=noAux", "experiment=full"):
        (sweep / job / "checkpoints").mkdir(parents=True)
        (sweep / job / "checkpoints" / "policy.pt").write_bytes(b"")  # only found here, never loaded
    (sweep / ".hydra").mkdir()
    cfg = evaluate_cfg("policies=[deepsocnav]", f"checkpoint={sweep}")
    assert checkpoints(cfg) == [str(sweep / j / "checkpoints" / "policy.pt") for j in ("experiment=full", "experiment=noAux")]
    run_dir = sweep / "experiment=full"
    assert checkpoints(evaluate_cfg(f"checkpoint=['{run_dir}','{sweep / 'x.pt'}']")) == [
        str(run_dir / "checkpoints" / "policy.pt"), str(sweep / "x.pt")]
    with pytest.raises(ConfigError, match="checkpoint.*without checkpoints/policy.pt"):
        checkpoints(evaluate_cfg(f"checkpoint={sweep / '.hydra'}"))


def test_two_workers_give_the_same_numbers(evaluate_cfg, tmp_path) -> None:
    def run(workers: int, name: str) -> list[dict]:
        cfg = evaluate_cfg("episodes.max_episodes=1", "policies=[orca,sfm]", "report.videos=0", "report.plots=false",
                           f"workers={workers}")
        run_evaluation(cfg, tmp_path / name)
        keep = ("policy", "ped_id", "end", "steps", "social_score", "ade_m", "fde_m")
        return [{k: r[k] for k in keep} for r in csv.DictReader((tmp_path / name / "episodes.csv").open())]

    assert run(2, "two") == run(1, "one")


@pytest.mark.parametrize(
    "overrides, error, match",
    [
        (["policies=[deepsocnav]"], ConfigError, r"'checkpoint'.*deepsocnav needs checkpoint=PATH"),
        (["metrics.social_costs=[1.0,0.5]"], ConfigError, r"'metrics\.social_costs'"),
        (["datasets.names=[zara01-real]"], InputFileError, r"zara01-real: no manifest\.json, .*python -m factory\.run"),
        (["policies.orca.params.time_horizon_s=-1"], ConfigError, r"'policies\.orca': config 'orca\.time_horizon_s': must be finite and > 0"),
    ],
)
def test_bad_settings_are_named(evaluate_cfg, tmp_path, overrides, error, match) -> None:
    with pytest.raises(error, match=match):
        run_evaluation(evaluate_cfg(*overrides), tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_an_unknown_policy_or_policy_setting_fails_at_compose_time(evaluate_cfg) -> None:
    from hydra.errors import ConfigCompositionException

    with pytest.raises(MissingConfigException, match="policies/rvo"):
        evaluate_cfg("policies=[orca,rvo]")
    with pytest.raises(ConfigCompositionException, match="policies.orca.params.time_horizon"):
        evaluate_cfg("policies.orca.params.time_horizon=5")


def test_missing_checkpoint_fails_before_any_episode(evaluate_cfg, tmp_path) -> None:
    with pytest.raises(InputFileError, match="no such checkpoint"):
        run_evaluation(evaluate_cfg("policies=[deepsocnav]", f"checkpoint={tmp_path / 'nope.pt'}"), tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_checkpoint_for_another_camera_is_refused_up_front(evaluate_cfg, tmp_path) -> None:
    ckpt = tiny_checkpoint(tmp_path / "policy.pt", width_px=32, height_px=24)
    with pytest.raises(ConfigError, match=r"camera\.width_px.*32x24"):
        run_evaluation(evaluate_cfg("policies=[deepsocnav]", f"checkpoint={ckpt}"), tmp_path / "r")
