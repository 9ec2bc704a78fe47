"""The command lines of the issue, end to end on small real data (slow: subprocesses, a real render).

``python -m train.run -m experiment=full,noAux,T1,halfPreTrain,noPreTrain`` and a 2-process
``torchrun`` (gloo) run, on a real factory render of 8 Hotel pedestrians (64x48 camera, trained
at 32x24) plus a hand-built synthetic dataset of the same camera.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from common.paths import REPO_ROOT
from factory.dataset.reader import iter_trajectories
from factory.run.pipeline import run_factory
from tests.factory.conftest import compose_factory
from tests.train.conftest import write_dataset
from train.checkpoint import read_checkpoint
from train.policy import DeepSocNavPolicy

pytestmark = pytest.mark.slow
EXPERIMENTS = ("full", "noAux", "T1", "halfPreTrain", "noPreTrain")
TINY_PRESET = """# @package _global_
model: {conv_channels: [4, 8], conv_kernels: [3, 3], conv_strides: [2, 2], pool_grid: [2, 2], frame_mlp: [16],
        pos_mlp: [8], lstm_hidden: 16, velocity_mlp: [16], decoder_channels: [8, 4]}
data: {input_width_px: 32, input_height_px: 24, batch_size: 4, workers: 1, shuffle_pool: 4, train_stride: 2,
       val_stride: 2, val_fraction: 0.2}
stages: {pretrain: {epochs: 1}, finetune: {epochs: 2}}
threads: 1
progress: false
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> tuple[Path, Path]:
    """(data root with hotel-real + hotel-synthetic, extra config dir with preset/tiny.yaml)."""
    root = tmp_path_factory.mktemp("e2e")
    run_factory(compose_factory(["camera.width_px=64", "camera.height_px=48", "+scene=hotel",
                                 "select.max_pedestrians=8", "unit_size=4", f"out_dir={root / 'hotel-real'}",
                                 "progress=false"]))
    write_dataset(root / "hotel-synthetic", [("synthetic", "train", [(p, 12 + p % 5) for p in range(24)])],
                  hw=(48, 64), scene="hotel")
    conf = root / "conf"
    (conf / "preset").mkdir(parents=True)
    (conf / "preset" / "tiny.yaml").write_text(TINY_PRESET)
    return root, conf


def _args(root: Path, conf: Path) -> list[str]:
    return ["preset=tiny", f"hydra.searchpath=[file://{conf}]", f"data.root={root}",
            "stages.pretrain.datasets=[hotel-synthetic]", "stages.finetune.datasets=[hotel-real]"]


def _run(cmd: list[str], timeout_s: float) -> None:
    done = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout_s)
    assert done.returncode == 0, done.stderr[-4000:]


def test_five_experiment_multirun(setup: tuple[Path, Path], tmp_path: Path) -> None:
    root, conf = setup
    sweep = tmp_path / "sweep"
    _run([sys.executable, "-m", "train.run", "-m", f"experiment={','.join(EXPERIMENTS)}", *_args(root, conf),
          f"hydra.sweep.dir={sweep}"], timeout_s=900)
    names = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    assert names == sorted(f"experiment={e},preset=tiny" for e in EXPERIMENTS)
    out = {e: sweep / f"experiment={e},preset=tiny" for e in EXPERIMENTS}
    for job in out.values():
        assert not (job / ".hydra").exists()  # the trainer's config.yaml is the run's only config copy
        for name in ("config.yaml", "metrics.csv", "results.json", "checkpoints/last.pt"):
            assert (job / name).is_file(), job / name
        assert any((job / "tb").iterdir())
    results = {e: json.loads((job / "results.json").read_text()) for e, job in out.items()}
    policies = {e: read_checkpoint(job / "checkpoints" / "policy.pt") for e, job in out.items()}
    assert not policies["noAux"].model_spec.depth_head and policies["full"].model_spec.depth_head
    assert policies["T1"].model_spec.frames == 1 and policies["full"].model_spec.frames == 10
    assert results["noPreTrain"]["stages"]["pretrain"]["status"].startswith("skipped: disabled")
    assert not (out["noPreTrain"] / "checkpoints" / "pretrain.pt").exists()
    full_n = results["full"]["stages"]["pretrain"]["train_trajectories"]
    half_n = results["halfPreTrain"]["stages"]["pretrain"]["train_trajectories"]
    assert 0 < half_n < full_n
    assert len({r["data_hash"] for r in results.values()}) == 1  # one data set, one normalisation
    assert len({json.dumps(r["normaliser"]) for r in results.values()}) == 1

    # The evaluator's view: the full policy steps on a real rendered frame.
    policy = DeepSocNavPolicy.load(out["full"] / "checkpoints" / "policy.pt")
    traj = next(iter_trajectories(root / "hotel-real"))
    xy = [traj.meta.x_m[0], traj.meta.y_m[0]]
    v = policy.step(policy.prepare_depth(traj.depth_mm[0]), xy, traj.meta.goal_m)
    assert v.shape == (2,) and np.all(np.isfinite(v))


def test_torchrun_two_processes_gloo(setup: tuple[Path, Path], tmp_path: Path) -> None:
    root, conf = setup
    run_dir = tmp_path / "ddp"
    _run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "-m", "train.run",
          *_args(root, conf), f"hydra.run.dir={run_dir}"], timeout_s=600)
    results = json.loads((run_dir / "results.json").read_text())
    assert results["world_size"] == 2 and results["finished"]
    assert results["stages"]["pretrain"]["status"] == results["stages"]["finetune"]["status"] == "done"
    ckpt = read_checkpoint(run_dir / "checkpoints" / "policy.pt")
    assert ckpt.progress["stage"] == "finetune"
    with open(run_dir / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 and all(int(r["train_windows"]) % (4 * 2) == 0 for r in rows)  # whole batches x 2 ranks
