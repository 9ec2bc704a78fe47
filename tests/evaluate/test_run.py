"""Tiny end-to-end evaluations on the real BIWI data producing the report files."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from common.errors import ConfigError, InputFileError
from evaluate.config import checkpoints
from evaluate.evaluation import policy_entries, run_evaluation


def tiny_checkpoint(path: Path, width_px: int = 64, height_px: int = 48, frames: int = 3) -> Path:
    """An untrained DeepSocNav checkpoint in the trainer's format (random weights, tiny network)."""
    import torch

    from train.checkpoint import Checkpoint, PolicyInputs, save_checkpoint
    from train.inputs import PositionNormaliser
    from train.model import DeepSocNav, ModelSpec

    torch.manual_seed(0)
    spec = ModelSpec(
        frames=frames, in_height_px=height_px // 2, in_width_px=width_px // 2, conv_channels=(4, 8),
        conv_kernels=(3, 3), conv_strides=(2, 2), pool_grid=(2, 2), frame_mlp=(16,), pos_mlp=(8, 8),
        lstm_hidden=16, lstm_layers=1, velocity_mlp=(8,), depth_head=False,
    )
    inputs = PolicyInputs(frames=frames, input_height_px=spec.in_height_px, input_width_px=spec.in_width_px,
                          native_height_px=height_px, native_width_px=width_px, max_range_m=7.0, pool="mean",
                          pad_start=True)
    save_checkpoint(path, Checkpoint(model_spec=spec, model=DeepSocNav(spec).state_dict(), inputs=inputs,
                                     normaliser=PositionNormaliser(-12.0, 16.0, -12.0, 22.0), config={}, manifests={},
                                     seen=()))
    return path


@pytest.fixture(scope="module")
def hotel_report(tmp_path_factory) -> tuple:
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    out = tmp_path_factory.mktemp("eval") / "report"
    cfg = compose_evaluate([*TINY_CAMERA, "progress=false", "episodes.scenes=[hotel]", "episodes.max_episodes=2",
                            "policies=[cv,sfm,gt,orca]", "report.videos=1", "report.video_every=5"])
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


def test_deepsocnav_checkpoints_make_an_ablation_table(tmp_path) -> None:
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    full = tiny_checkpoint(tmp_path / "experiment=full" / "checkpoints" / "policy.pt")
    no_aux = tiny_checkpoint(tmp_path / "experiment=noAux" / "checkpoints" / "policy.pt")
    cfg = compose_evaluate([*TINY_CAMERA, "progress=false", "episodes.scenes=[eth]", "episodes.max_episodes=1",
                            "episodes.time_limit_factor=0.2", "episodes.time_limit_extra_s=1.0",
                            "policies=[deepsocnav,gt]", f"checkpoint=['{full}','{no_aux}']", "report.videos=0",
                            "report.plots=false"])
    assert [e.label for e in policy_entries(cfg)] == ["gt", "deepsocnav[full]", "deepsocnav[noAux]"]
    result = run_evaluation(cfg, tmp_path / "report")
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Ablations" in md and "0.042" in md  # the paper's noAux social score beside ours
    for label in ("deepsocnav[full]", "deepsocnav[noAux]"):
        record = next(r for r in result.records if r.policy == label)
        assert len(record.positions_m) > 1 and record.end in ("timeout", "arrived", "passed")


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


def test_two_workers_give_the_same_numbers(tmp_path) -> None:
    from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

    def run(workers: int, name: str) -> list[dict]:
        cfg = compose_evaluate([*TINY_CAMERA, "progress=false", "episodes.max_episodes=1", "policies=[orca,sfm]",
                                "report.videos=0", "report.plots=false", f"workers={workers}"])
        run_evaluation(cfg, tmp_path / name)
        keep = ("policy", "ped_id", "end", "steps", "social_score", "ade_m", "fde_m")
        return [{k: r[k] for k in keep} for r in csv.DictReader((tmp_path / name / "episodes.csv").open())]

    assert run(2, "two") == run(1, "one")


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["policies=[deepsocnav]"], "checkpoint"),
        (["policies=[orca,rvo]"], "policies"),
        (["episodes.scenes=[zara01]"], "episodes.scenes"),
        (["metrics.social_costs=[1.0,0.5]"], "metrics.social_costs"),
    ],
)
def test_bad_settings_are_named(evaluate_cfg, tmp_path, overrides, key) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run_evaluation(evaluate_cfg(*overrides), tmp_path)


def test_missing_checkpoint_fails_before_any_episode(evaluate_cfg, tmp_path) -> None:
    with pytest.raises(InputFileError, match="no such checkpoint"):
        run_evaluation(evaluate_cfg("policies=[deepsocnav]", f"checkpoint={tmp_path / 'nope.pt'}"), tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_checkpoint_for_another_camera_is_refused_up_front(evaluate_cfg, tmp_path) -> None:
    ckpt = tiny_checkpoint(tmp_path / "policy.pt", width_px=32, height_px=24)
    with pytest.raises(ConfigError, match=r"camera\.width_px.*32x24"):
        run_evaluation(evaluate_cfg("policies=[deepsocnav]", f"checkpoint={ckpt}"), tmp_path / "r")
