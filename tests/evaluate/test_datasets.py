"""The evaluator takes its split and crowd from real factory datasets, and refuses what does not fit:
another camera, rate or raw data than the dataset's, shards split otherwise than the factory's code
splits them, and checkpoints that trained on the evaluated pedestrians."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from common.errors import ConfigError, InputFileError
from common.paths import REPO_ROOT
from evaluate.datasets import open_datasets
from evaluate.evaluation import run_evaluation
from factory.sources.population import split_of
from tests.evaluate.conftest import DATASET_PEDS, TINY_CAMERA, render_dataset
from tests.evaluate.test_run import tiny_checkpoint, trained_on
from tests.factory.dataset_fixtures import downgrade_dataset

TEST_PED = {"hotel": 15, "eth": 17}  # the test-split pedestrian each tiny dataset records


def copy_dataset(src: Path, dst: Path, **config_changes) -> Path:
    """A copy of a dataset, its manifest's recorded config changed (what another factory run would record)."""
    shutil.copytree(src, dst)
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest["config"].update(config_changes)
    (dst / "manifest.json").write_text(json.dumps(manifest, sort_keys=True, indent=1) + "\n")
    return dst


def test_the_population_and_split_are_the_datasets(evaluate_cfg, datasets_root, data_root) -> None:
    datasets = open_datasets(evaluate_cfg(), data_root)
    assert [d.name for d in datasets] == ["hotel", "eth"]
    for d in datasets:
        assert d.location == str(datasets_root / f"{d.name}-real") and (d.split_seed, d.test_fraction) == (0, 0.1)
        test = {p.track.ped_id for p in d.population if p.split == "test"}
        assert TEST_PED[d.name] in test and not test & (set(DATASET_PEDS[d.name]) - {TEST_PED[d.name]})
        assert all(p.split == split_of(d.name, "real", p.track.ped_id, 0, 0.1) for p in d.population)
    assert [len(d.population) for d in datasets] == [389, 360]  # every BIWI pedestrian (in /work/ds manifests too)


@pytest.mark.parametrize("override, key", [("camera.width_px=32", "camera.width_px"),
                                           ("camera.hfov_deg=90", "camera.hfov_deg"),
                                           ("humans.body_radius_m=0.25", "humans.body_radius_m"),
                                           ("episodes.rate_hz=5", "episodes.rate_hz")])
def test_a_dataset_made_otherwise_is_refused(evaluate_cfg, tmp_path, override, key) -> None:
    with pytest.raises(ConfigError, match=rf"'{key}': .*hotel-real was made with .*this evaluation has"):
        run_evaluation(evaluate_cfg(override), tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_changed_raw_data_is_refused(evaluate_cfg, data_root, tmp_path) -> None:
    copy = tmp_path / "data"
    shutil.copytree(data_root / "ewap_dataset" / "seq_hotel", copy / "ewap_dataset" / "seq_hotel")
    obsmat = copy / "ewap_dataset" / "seq_hotel" / "obsmat.txt"
    lines = obsmat.read_text().splitlines(keepends=True)
    obsmat.write_text("".join(lines[:-1]))  # one annotation less
    with pytest.raises(InputFileError, match=r"data/ewap_dataset/seq_hotel/obsmat\.txt: sha256 .* is not the .* that "
                                             r".*hotel-real was made from"):
        run_evaluation(evaluate_cfg("datasets.names=[hotel-real]", f"data_root={copy}"), tmp_path / "r")


def test_shards_split_otherwise_than_the_factorys_code_are_refused(evaluate_cfg, datasets_root, tmp_path) -> None:
    # The manifest says seed 1, but its shards were split with seed 0 (as if the split code had changed).
    seed = next(s for s in range(1, 50) if split_of("hotel", "real", TEST_PED["hotel"], s, 0.1) == "train")
    copy_dataset(datasets_root / "hotel-real", tmp_path / "hotel-real", seed=seed)
    with pytest.raises(InputFileError, match=r"hotel_real_000015 is in the dataset's test split but in the train split"):
        run_evaluation(evaluate_cfg(f"datasets.root={tmp_path}", "datasets.names=[hotel-real]"), tmp_path / "r")


def test_synthetic_duplicate_and_unreadable_datasets_are_refused(evaluate_cfg, datasets_root, tmp_path) -> None:
    copy_dataset(datasets_root / "hotel-real", tmp_path / "hotel-synthetic", agents="synthetic")
    with pytest.raises(ConfigError, match=r"'datasets\.names'.*hotel-synthetic holds agents=synthetic"):
        run_evaluation(evaluate_cfg(f"datasets.names=[{tmp_path / 'hotel-synthetic'}]"), tmp_path / "r")
    again = copy_dataset(datasets_root / "hotel-real", tmp_path / "hotel-again")
    with pytest.raises(ConfigError, match=r"'datasets\.names'.*two datasets of scene hotel"):
        run_evaluation(evaluate_cfg(f"datasets.names=[hotel-real,{again}]"), tmp_path / "r")
    scene = json.loads((datasets_root / "hotel-real" / "manifest.json").read_text())["config"]["scene"]
    newer = copy_dataset(datasets_root / "hotel-real", tmp_path / "hotel-newer", scene={**scene, "lights": "on"})
    with pytest.raises(InputFileError, match=r"hotel-newer/manifest\.json: config does not describe a dataset this "
                                             r"code can evaluate \(Key 'lights' not in 'SceneConfig'\)"):
        run_evaluation(evaluate_cfg(f"datasets.names=[{newer}]"), tmp_path / "r")


@pytest.mark.parametrize(
    "seen, split, match",
    [
        (lambda root: trained_on(root / "hotel-real"), "train", r"on the train split of .*hotel-real \(this very dataset\)"),
        (lambda root: trained_on(root / "hotel-real", split_seed=3), "test",
         r"drawn with seed 3 / test_fraction 0\.1; .*hotel-real draws scene hotel's split with 0 / 0\.1"),
    ],
    ids=["its-own-split", "split-drawn-otherwise"],
)
def test_a_checkpoint_is_never_evaluated_on_what_it_trained_on(evaluate_cfg, datasets_root, tmp_path, seen, split,
                                                               match) -> None:
    ckpt = tiny_checkpoint(tmp_path / "policy.pt", seen=(seen(datasets_root),))
    cfg = evaluate_cfg("datasets.names=[hotel-real]", "policies=[deepsocnav]", f"checkpoint={ckpt}",
                       f"episodes.split={split}")
    with pytest.raises(ConfigError, match="'checkpoint': .*policy.pt trained .* " + match):
        run_evaluation(cfg, tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_another_rendering_of_the_same_pedestrians_counts_as_seen(evaluate_cfg, datasets_root, tmp_path) -> None:
    other = render_dataset(tmp_path / "hotel-real-80", "hotel", "camera.width_px=80", "camera.height_px=60")
    ckpt = tiny_checkpoint(tmp_path / "policy.pt", seen=(trained_on(other),))
    cfg = evaluate_cfg("datasets.names=[hotel-real]", "policies=[deepsocnav]", f"checkpoint={ckpt}",
                       "episodes.split=train")
    with pytest.raises(ConfigError, match=r"hotel-real-80 \(the same pedestrians\)"):
        run_evaluation(cfg, tmp_path / "r")


def test_the_command_line_refuses_a_checkpoint_on_its_own_split_in_one_line(datasets_root, tmp_path) -> None:
    ckpt = tiny_checkpoint(tmp_path / "policy.pt", seen=(trained_on(datasets_root / "eth-real"),))
    args = [sys.executable, "-m", "evaluate.run", *TINY_CAMERA, f"datasets.root={datasets_root}",
            "datasets.names=[eth-real]", "policies=[deepsocnav]", f"checkpoint={ckpt}", "episodes.split=train",
            f"out_dir={tmp_path / 'r'}", f"hydra.run.dir={tmp_path / 'hydra'}"]
    done = subprocess.run(args, capture_output=True, text=True, cwd=REPO_ROOT, env={**os.environ, "PYTHONPATH": ""},
                          check=False)
    errors = [line for line in (done.stdout + done.stderr).splitlines() if "ERROR" in line]
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(errors) == 1 and "config 'checkpoint'" in errors[0] and "eth-real (this very dataset)" in errors[0]
    assert not (tmp_path / "r").exists()


def test_a_schema_1_dataset_opens_as_its_schema_2_twin(evaluate_cfg, datasets_root, data_root, tmp_path) -> None:
    """A dataset written before sample schema 2 (``depth.png``) is evaluated alike: same crowd, same split."""
    old = downgrade_dataset(Path(shutil.copytree(datasets_root / "hotel-real", tmp_path / "hotel-real")))
    (new_dataset,) = open_datasets(evaluate_cfg("datasets.names=[hotel-real]"), data_root)
    (old_dataset,) = open_datasets(evaluate_cfg(f"datasets.root={tmp_path}", "datasets.names=[hotel-real]"), data_root)
    assert old_dataset.location == str(old)
    assert [p.key for p in old_dataset.population] == [p.key for p in new_dataset.population]
    assert [p.split for p in old_dataset.population] == [p.split for p in new_dataset.population]
