"""The report's statistics: intervals in every table, paired differences to a reference, the closing
summary of ``python -m evaluate.run`` (real tiny evaluations of the BIWI test datasets)."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from common.errors import ConfigError
from common.paths import REPO_ROOT
from evaluate.episodes_csv import METRIC_KEYS
from evaluate.evaluation import run_evaluation
from evaluate.statistics import BootstrapSpec, mean_intervals, paired_difference_intervals
from tests.evaluate.conftest import TINY_CAMERA

CELL = re.compile(r"^(-?\d+\.\d+) \[(-?\d+\.\d+(?:e-\d+)?), (-?\d+\.\d+(?:e-\d+)?)\]$")  # value [low, high]
QUICK = ("report.videos=0", "report.plots=false", "report.bootstrap.resamples=2000", "episodes.max_episodes=1")


def table(md: str, title: str) -> list[dict[str, str]]:
    """The rows of the Markdown table under ``## title`` as header -> cell (repeated headers suffixed)."""
    block = md.split(f"## {title}\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    headers = [h.strip() for h in block[0].strip("|").split("|")]
    headers = [h if headers.index(h) == i else f"{h} {i}" for i, h in enumerate(headers)]
    return [dict(zip(headers, (c.strip() for c in line.strip("|").split("|")))) for line in block[2:]]


@pytest.fixture(scope="module")
def report(tmp_path_factory, datasets_root) -> tuple:
    from tests.evaluate.conftest import compose_evaluate

    out = tmp_path_factory.mktemp("stats") / "report"
    cfg = compose_evaluate([*TINY_CAMERA, "progress=false", "policies=[cv,gt,orca]", *QUICK], datasets_root)
    return run_evaluation(cfg, out), out


def test_every_metric_of_ours_has_its_interval_in_every_table(report) -> None:
    result, out = report
    md = (out / "report.md").read_text()
    ours = {"Social results (paper: Social results in online evaluation)": ["Social score", "Social (no group mates)",
                                                                            "Collisions / episode", "Success"],
            "Distance results (paper: Distance relative to GT during testing)": ["ADE [m]", "FDE [m]"],
            "Other metrics": ["Time to goal [s]", "Path length ratio", "Pedestrian collisions"],
            "Per scene": ["Social score", "Collisions / episode", "ADE [m]"]}
    for title, columns in ours.items():
        rows = [r for r in table(md, title) if "paper only" not in r["Model"]]
        assert rows, title
        for row in rows:
            for column in columns:
                match = CELL.match(row[column])
                assert match, (title, column, row[column])
                value, low, high = map(float, match.groups())
                assert low <= value + 5e-3 and value <= high + 5e-3, (title, column, row[column])
    social = {r["Model"]: r for r in table(md, "Social results (paper: Social results in online evaluation)")}
    assert social["cv"]["Social score"].startswith(f"{result.summary['cv']['social_score']:.3f} [")
    assert social["gt"]["paper"] == "0.034", "the paper's numbers stay plain"
    assert "percentile bootstrap" in md and "2,000 resamples of the 2 episodes" in md
    assert "0.034" in (out / "report.html").read_text() and "[" in (out / "report.html").read_text()


def test_intervals_are_the_bootstrap_of_the_episodes_csv(report) -> None:
    result, out = report
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    spec = BootstrapSpec(2000, 0, 0.95)

    def values(policy: str) -> np.ndarray:
        return np.array([[float(r[k]) for k in METRIC_KEYS] for r in rows if r["policy"] == policy])

    expected = dict(zip(METRIC_KEYS, mean_intervals(values("cv"), spec)))
    assert result.intervals["cv"] == expected
    assert result.intervals["cv"]["collisions"].estimate == result.summary["cv"]["collisions"]
    ade = paired_difference_intervals(values("gt"), values("cv"), spec)[METRIC_KEYS.index("ade_m")]
    md = (out / "report.md").read_text()
    diff = {(r["Metric"], r["A − B"]): r for r in table(md, "Difference to cv")}
    cell = f"{ade.estimate:.2f} [{ade.low:.2f}, {ade.high:.2f}]"
    assert diff[("ADE [m]", "gt − cv")]["Difference [interval]"] == cell
    # gt replays the pedestrian (ADE 0), cv walks straight (ADE > 0 in every episode): lower in every resample
    assert diff[("ADE [m]", "gt − cv")]["A is"] == "lower" and ade.high < 0
    assert diff[("Success", "orca − cv")]["A is"] == "not distinguishable"  # both reach every goal
    assert {r["A − B"] for r in diff.values()} == {"gt − cv", "orca − cv"}
    assert "every policy compared with cv" in md


def test_the_reference_is_a_setting_and_a_wrong_one_is_named(evaluate_cfg, tmp_path) -> None:
    cfg = evaluate_cfg("datasets.names=[hotel-real]", "policies=[gt,orca]", "report.reference=orca", *QUICK)
    run_evaluation(cfg, tmp_path / "r")
    md = (tmp_path / "r" / "report.md").read_text()
    assert "## Difference to orca" in md and "gt − orca" in md
    cfg = evaluate_cfg("datasets.names=[hotel-real]", "policies=[gt,orca]", *QUICK)
    run_evaluation(cfg, tmp_path / "none")
    md = (tmp_path / "none" / "report.md").read_text()
    assert "## Difference to" not in md and "no reference policy to compare with (cv not evaluated" in md
    with pytest.raises(ConfigError, match=r"'report.reference': 'cvv' is not among the policies compared: gt, orca"):
        run_evaluation(evaluate_cfg("policies=[gt,orca]", "report.reference=cvv"), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("override, key", [("report.bootstrap.resamples=0", "report.bootstrap.resamples"),
                                           ("report.bootstrap.confidence=1.5", "report.bootstrap.confidence")])
def test_bad_bootstrap_settings_are_named(evaluate_cfg, tmp_path, override: str, key: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(f"'{key}'")):
        run_evaluation(evaluate_cfg("policies=[gt]", override), tmp_path / "r")


def test_the_command_line_ends_with_the_headline_table_then_the_report(datasets_root, tmp_path) -> None:
    out = tmp_path / "r"
    args = [sys.executable, "-m", "evaluate.run", *TINY_CAMERA, f"datasets.root={datasets_root}",
            "datasets.names=[eth-real]", "policies=[gt,cv]", "progress=false", *QUICK, f"out_dir={out}",
            f"hydra.run.dir={tmp_path / 'hydra'}"]
    done = subprocess.run(args, capture_output=True, text=True, cwd=REPO_ROOT, env={**os.environ, "PYTHONPATH": ""},
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.endswith("1 episode, mean [interval]"))
    assert lines[start + 1].split() == ["Model", "Social", "score", "Collisions", "/", "episode", "Success", "ADE",
                                        "[m]", "FDE", "[m]"]
    assert [line.split()[0] for line in lines[start + 3:start + 5]] == ["gt", "cv"]
    assert re.search(r"^cv +\d\.\d{3} \[\d\.\d{3}, \d\.\d{3}\] ", lines[start + 4])
    assert "95% percentile bootstrap over episodes" in lines[start + 5]
    assert f"report: {out / 'report.md'} (" in lines[start + 6]
    assert len(lines) == start + 7, "the table and the report's path are the last lines"
