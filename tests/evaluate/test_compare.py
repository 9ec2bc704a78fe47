"""``python -m evaluate.compare`` on the episodes.csv of real tiny evaluations (and edited copies of them)."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from common.errors import ConfigError
from evaluate.compare import Comparison, checkpoint_names, main, with_pools
from evaluate.comparison import EpisodeValues
from evaluate.evaluation import run_evaluation
from tests.evaluate.conftest import TINY_CAMERA, compose_evaluate

QUICK = ("datasets.names=[hotel-real]", "report.videos=0", "report.plots=false", "report.bootstrap.resamples=2000")


@pytest.fixture(scope="module")
def reports(tmp_path_factory, datasets_root) -> dict[str, Path]:
    """Two evaluations of the same 2 Hotel episodes (cv in both) and one of only the first."""
    root = tmp_path_factory.mktemp("compare")
    runs = {"a": ("policies=[cv,gt]", "episodes.max_episodes=2"),
            "b": ("policies=[cv,orca]", "episodes.max_episodes=2"),
            "short": ("policies=[cv,orca]", "episodes.max_episodes=1")}
    for name, overrides in runs.items():
        cfg = compose_evaluate([*TINY_CAMERA, "progress=false", *QUICK, *overrides], datasets_root)
        run_evaluation(cfg, root / name / "report")
    return {name: root / name / "report" for name in runs}


def run(capsys, *args: str) -> tuple[int, str, str]:
    status = main([*args, "--resamples", "2000"])
    out, err = capsys.readouterr()
    return status, out, err


def cells(text: str, title: str) -> list[list[str]]:
    """The cells of a printed table's rows (two or more spaces apart), header, rule and note left out."""
    block = text.split(f"\n{title}\n", 1)[1].split("\n\n", 1)[0].splitlines()[2:]
    return [re.split(r"  +", line.strip()) for line in block if not line.startswith("[low, high]")]


def rows_of(text: str, title: str) -> dict[str, list[str]]:
    """A printed table: first cell -> the others."""
    return {c[0]: c[1:] for c in cells(text, title)}


def differences(text: str, title: str) -> dict[tuple[str, str], list[str]]:
    """A printed difference table: (metric, 'A − B') -> [difference [interval], verdict]."""
    return {(c[0], c[1]): c[2:] for c in cells(text, title)}


def test_one_report_gives_back_its_own_intervals(reports, capsys) -> None:
    status, out, err = run(capsys, str(reports["a"]))
    assert status == 0, err
    md = (reports["a"] / "report.md").read_text()
    social_row = next(line for line in md.splitlines() if line.startswith("| cv |")).split(" | ")  # social results
    means = rows_of(out, "Mean [interval]")
    assert means["cv"][0] == social_row[1] and "[" in social_row[1], "the same resamples as the report"
    assert out.startswith(f"episodes: 2 (hotel 2); policies: 2; reports: {reports['a']}\n")
    assert differences(out, "Difference to cv")[("ADE [m]", "gt − cv")][1] == "lower"


def test_two_reports_of_the_same_episodes_are_paired(reports, capsys, tmp_path) -> None:
    status, out, err = run(capsys, str(reports["a"]), str(reports["b"] / "episodes.csv"), "--metrics", "collisions",
                           "ade_m", "--markdown", str(tmp_path / "cmp.md"))
    assert status == 0, err
    assert list(rows_of(out, "Mean [interval]")) == ["gt", "cv", "orca"]  # as they first appear
    assert "cv: the same values in a/report, b/report (kept once)" in out
    diff = differences(out, "Difference to cv")
    assert set(diff) == {(m, f"{p} − cv") for m in ("Collisions / episode", "ADE [m]") for p in ("gt", "orca")}
    assert "Ablations" not in out, "no checkpoint rows"
    md = (tmp_path / "cmp.md").read_text()
    assert "## Difference to cv" in md and "| ADE [m] | gt − cv | " in md


def test_different_episodes_are_refused_or_paired_on_their_intersection(reports, capsys) -> None:
    status, out, err = run(capsys, str(reports["a"]), str(reports["short"]))
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and "episodes.csv" in err and "1 shared: pass --intersect" in err
    status, out, err = run(capsys, str(reports["a"]), str(reports["short"]), "--intersect")
    assert status == 0, err
    assert out.startswith("episodes: 1 (hotel 1); policies: 3;")
    assert "gt: 1 of its 2 episodes dropped (not in every report)" in out
    assert "cv: different values in several reports" not in out and "cv: 1 of its 2 episodes dropped" in out


def rewrite(source: Path, target: Path, policy: str, checkpoint: str | None, keep=("cv", "gt")) -> Path:
    """A copy of an episodes.csv with its gt rows relabelled as a checkpoint row (None: no checkpoint column)."""
    rows = list(csv.DictReader(source.open()))
    target.mkdir(parents=True)
    fields = [f for f in rows[0] if checkpoint is not None or f != "checkpoint"]
    with (target / "episodes.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fields, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            if row["policy"] in keep:
                if row["policy"] == "gt":
                    row.update(policy=policy, checkpoint=checkpoint)
                writer.writerow(row)
    return target


def test_checkpoints_of_separate_runs_stay_apart_and_are_compared_pairwise(reports, capsys, tmp_path) -> None:
    csv_a, csv_b = reports["a"] / "episodes.csv", reports["b"] / "episodes.csv"
    one = rewrite(csv_a, tmp_path / "eval-1", "deepsocnav", "/runs/cpu/checkpoints/policy.pt")
    two = rewrite(csv_a, tmp_path / "eval-2", "deepsocnav", "/runs/cpu_2k/checkpoints/policy.pt")
    old = rewrite(csv_b, tmp_path / "eval-old", "deepsocnav", None, keep=("cv", "orca"))  # a report of before
    status, out, err = run(capsys, str(one), str(two), str(old), "--metrics", "ade_m")
    assert status == 0, err
    assert "no config.yaml beside " in out and "its episode rules are not checked" in out
    assert list(rows_of(out, "Mean [interval]")) == ["deepsocnav[cpu]", "cv", "deepsocnav[cpu_2k]", "orca"]
    pairwise = differences(out, "Ablations: pairwise differences")
    assert pairwise == {("ADE [m]", "deepsocnav[cpu] − deepsocnav[cpu_2k]"): ["0.00 [0.00, 0.00]",
                                                                             "not distinguishable"]}
    # the same run dir name twice: the next directory up tells them apart; the old file has no checkpoint
    # column, so its `deepsocnav` (per-checkpoint in conf/policies) is labelled as it was
    same = rewrite(csv_a, tmp_path / "eval-3", "deepsocnav", "/runs/v2/cpu/checkpoints/policy.pt")
    old = rewrite(csv_a, tmp_path / "eval-4", "deepsocnav", None, keep=("gt",))
    status, out, err = run(capsys, str(one), str(same), str(old), "--pairwise", "--reference", "deepsocnav")
    assert status == 0, err
    assert list(rows_of(out, "Mean [interval]")) == ["deepsocnav[runs/cpu]", "cv", "deepsocnav[v2/cpu]",
                                                      "deepsocnav"]
    assert "Ablations" not in out and "Difference to deepsocnav" in out


def test_reports_under_other_settings_or_not_of_the_evaluator_are_refused(reports, capsys, tmp_path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "episodes.csv").write_bytes((reports["b"] / "episodes.csv").read_bytes())
    config = (reports["b"] / "config.yaml").read_text()
    (other / "config.yaml").write_text(config.replace("time_limit_factor: 2.0", "time_limit_factor: 3.0"))
    status, _, err = run(capsys, str(reports["a"]), str(other))
    assert status == 2 and "evaluated under other settings" in err and "episodes.time_limit_factor (2.0 vs 3.0)" in err
    (other / "config.yaml").write_text("episodes: [unclosed\n")
    status, _, err = run(capsys, str(reports["a"]), str(other))
    assert status == 2 and len(err.splitlines()) == 1 and "config.yaml: not a saved evaluation config" in err
    (other / "episodes.csv").write_text("policy,scene\ncv,hotel\n")
    status, _, err = run(capsys, str(other))
    assert status == 2 and err.strip().endswith("episodes.csv:1: no column ped_id, social_score, collisions, "
                                                "success, ade_m, fde_m (not an evaluator episodes.csv?)")
    status, _, err = run(capsys, str(reports["a"]), "--reference", "orca")
    assert status == 2 and "'--reference': 'orca' is not among the policies compared: gt, cv" in err
    status, _, err = run(capsys, str(tmp_path / "nothing"))
    assert status == 2 and f"{tmp_path / 'nothing'}: no such file" in err


def test_checkpoint_rows_are_named_by_run_and_exported_files_by_their_stem() -> None:
    names = checkpoint_names(["runs/a/checkpoints/policy.pt", "runs/b/checkpoints/policy.pt",
                              "docs/x/egoPace-cpu_2k-policy.pt", "docs/x/ego-cpu_2k-policy.pt", "shared/c/policy.pt"])
    assert list(names.values()) == ["a", "b", "egoPace-cpu_2k-policy", "ego-cpu_2k-policy", "c"]


def test_a_pooled_row_is_the_per_episode_mean_of_its_rows_and_bad_pools_name_the_option() -> None:
    keys = (("hotel", 1), ("hotel", 2), ("eth", 3))
    values = {"cv": np.array([[1.0], [0.0], [2.0]]), "a": np.array([[0.0], [1.0], [np.nan]]),
              "b": np.array([[2.0], [0.0], [1.0]])}
    comparison = Comparison(EpisodeValues(keys, ("collisions",), values), ["a", "b"], [])
    pooled = with_pools(comparison, ["ab=a,b"])
    assert pooled.data.labels == ["cv", "a", "b", "ab"] and pooled.checkpoints == ["a", "b", "ab"]
    np.testing.assert_array_equal(pooled.data.values["ab"], [[1.0], [0.5], [np.nan]])
    assert comparison.data.labels == ["cv", "a", "b"]  # the input is left as it was
    for bad in ("ab=a", "ab", "=a,b", "ab=a,c", "cv=a,b"):
        with pytest.raises(ConfigError, match="--pool"):
            with_pools(comparison, [bad])
