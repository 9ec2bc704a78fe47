"""``python -m evaluate.learning_curve`` on real tiny evaluations of tiny checkpoints."""

from __future__ import annotations

from pathlib import Path

import pytest

from evaluate.evaluation import run_evaluation
from evaluate.learning_curve import main
from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate
from tests.evaluate.test_run import tiny_checkpoint

QUICK = ("datasets.names=[hotel-real]", "report.videos=0", "report.plots=false", "report.bootstrap.resamples=500",
         "episodes.max_episodes=2", "progress=false")


def _train_dir(path: Path, windows: int) -> Path:
    path.mkdir(parents=True)
    (path / "metrics.csv").write_text("stage,epoch,windows_seen,train_lv,val_lv\n"
                                      f"pretrain,0,{windows // 2},0.9,1.0\nfinetune,0,{windows},0.25,{windows / 1e4}\n")
    return path


def test_a_curve_of_two_runs_against_the_baselines(datasets_root, tmp_path: Path, capsys) -> None:
    run_evaluation(compose_evaluate([*TINY_CAMERA, *QUICK, "policies=[cv,gt]"], datasets_root), tmp_path / "base")
    args = ["--baselines", str(tmp_path / "base"), "--out", str(tmp_path / "curve"), "--resamples", "500"]
    for name, windows in (("small", 1000), ("large", 5000)):
        ckpt = tiny_checkpoint(tmp_path / name / "policy.pt")
        cfg = compose_evaluate([*TINY_CAMERA, *QUICK, "policies=[deepsocnav]", f"checkpoint={ckpt}"], datasets_root)
        run_evaluation(cfg, tmp_path / f"{name}-report")
        args += ["--run", f"{name}={_train_dir(tmp_path / f'{name}-train', windows)}:{tmp_path / f'{name}-report'}"]
    assert main(args) == 0, capsys.readouterr().err
    md = (tmp_path / "curve" / "learning_curve.md").read_text()
    assert "| small | 1,000 | 0.2500 | 0.1000 |" in md and "| large | 5,000 | 0.2500 | 0.5000 |" in md
    assert "| Collisions / episode | large − cv |" in md and "| gt |" in md
    assert (tmp_path / "curve" / "learning_curve.png").stat().st_size > 10_000


@pytest.mark.parametrize(("run", "message"), [("x=/nowhere:/nowhere", "no metrics.csv"), ("nolabel", "LABEL=")])
def test_bad_runs_are_one_line(tmp_path: Path, capsys, run: str, message: str) -> None:
    assert main(["--baselines", str(tmp_path), "--out", str(tmp_path / "o"), "--run", run]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not (tmp_path / "o").exists()
