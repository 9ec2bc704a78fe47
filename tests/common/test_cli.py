"""The entry points' shared behaviour (common/cli.py), run as a user runs them: ``python -m <app>`` in a
fresh directory.

- A misspelt key added with ``+`` is refused by every app: one line naming it and the closest valid
  key, exit 2, and nothing written (no Hydra run directory, no dataset, no training run).
- ``--help`` lists the app's own config groups and their option files, never the ``schema`` nodes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from common.paths import DATA_ROOT_ENV, REPO_ROOT

# app: (a '+' addition with a typo, what the error names as the closest valid key, an override that
# would make the run fail fast, with another message, if the typo got through).
TYPOS = {
    "factory.run": ("+camera.widht_px=10", "camera.width_px", ["+scene=hotel", "select.ped_ids=[999999]"]),
    "train.run": ("+stages.pretrain.max_trajectory=3", "stages.pretrain.max_trajectories", ["data.root=missing"]),
    "evaluate.run": ("+episodes.max_episode=2", "episodes.max_episodes", ["datasets.root=missing"]),
}
GROUPS = {
    "factory.run": "camera humans scene synthetic writer",
    "train.run": "data experiment loss model preset",
    "evaluate.run": "camera humans policies",
}


def run_app(app: str, args: list[str], cwd: Path, data_root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, DATA_ROOT_ENV: str(data_root), "PYTHONPATH": str(REPO_ROOT)}
    return subprocess.run([sys.executable, "-m", app, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("app", sorted(TYPOS))
def test_a_misspelt_plus_key_is_refused_before_anything_is_written(app: str, tmp_path: Path, data_root: Path) -> None:
    typo, closest, fail_fast = TYPOS[app]
    key = typo[1:].split("=")[0]
    done = run_app(app, [*fail_fast, typo, f"out_dir={tmp_path / 'out'}"], tmp_path, data_root)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    assert done.returncode == 2, lines
    assert lines == [f"error: config '{key}': unknown key (no schema declares it, and a '+' override cannot add "
                     f"one); the closest valid key is {closest}"]
    assert list(tmp_path.iterdir()) == [], "the refused run wrote something"


@pytest.mark.parametrize("app", sorted(GROUPS))
def test_help_lists_the_apps_own_groups_without_schema_nodes(app: str, tmp_path: Path, data_root: Path) -> None:
    done = run_app(app, ["--help"], tmp_path, data_root)
    assert done.returncode == 0, done.stderr
    groups = done.stdout.split("== Configuration groups ==")[1].split("== Config ==")[0]
    listed = dict(re.findall(r"^(\w+): (.*)$", groups, flags=re.M))
    assert sorted(listed) == GROUPS[app].split()
    assert not any("schema" in options for options in listed.values()), listed
    for group, options in listed.items():
        assert options.split(", ") == sorted(p.stem for p in (REPO_ROOT / "conf" / group).glob("*.yaml"))
