"""The README's "Try it small" block stays true.

- Default suite (a second): the block is run by bash with a ``python`` that only records its
  arguments, so the commands are exactly what a user's shell would run; each one's overrides are
  composed against its app's config and schemas, and checked as its entry point checks them.
- Slow (about two minutes on 2 cores): the block runs as it is, start to finish, in a fresh directory.
"""

from __future__ import annotations

import importlib
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from common.paths import DATA_ROOT_ENV, REPO_ROOT, compose_config
from common.schemas import check_known_keys

APPS = {  # module: (primary config, the module with its schemas' register_configs and validate_<config>_config)
    "factory.run": ("factory", "factory.config"),
    "train.run": ("train", "train.config"),
    "evaluate.run": ("evaluate", "evaluate.config"),
}


def try_it_small() -> str:
    """The bash block of the README's "Try it small" section."""
    section = (REPO_ROOT / "README.md").read_text().split("\n## Try it small\n", 1)[1].split("\n## ", 1)[0]
    (block,) = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return block


def run_block(cwd: Path, path_dirs: list[Path]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": os.pathsep.join([*map(str, path_dirs), os.environ["PATH"]]),
           DATA_ROOT_ENV: os.environ.get(DATA_ROOT_ENV) or str(REPO_ROOT.parent / "shared" / "data")}
    return subprocess.run(["bash", "-euo", "pipefail", "-c", try_it_small()], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=1800)


def test_every_command_of_try_it_small_composes(tmp_path: Path) -> None:
    shim = tmp_path / "bin" / "python"
    shim.parent.mkdir()
    log = tmp_path / "argv.log"
    shim.write_text(f"#!/bin/sh\nfor a in \"$@\"; do printf '%s\\037' \"$a\"; done >> {log}\necho >> {log}\n")
    shim.chmod(shim.stat().st_mode | stat.S_IEXEC)
    done = run_block(tmp_path, [shim.parent])
    assert done.returncode == 0, done.stderr
    commands = [line.rstrip("\x1f").split("\x1f") for line in log.read_text().splitlines()]
    assert [c[1] for c in commands] == ["factory.run"] * 2 + ["train.run"] * 3 + ["evaluate.run"]
    for _, module, *overrides in commands:
        config_name, schemas = APPS[module]
        config = importlib.import_module(schemas)
        config.register_configs()
        cfg = compose_config(config_name, overrides)
        check_known_keys(cfg)
        getattr(config, f"validate_{config_name}_config")(cfg)


@pytest.mark.slow
def test_try_it_small_runs_as_written(tmp_path: Path) -> None:
    done = run_block(tmp_path, [Path(sys.executable).parent])
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    assert "stopped, resumable" in output and "resuming from" in output and "already complete" in output
    small = tmp_path / "outputs" / "small"
    assert (small / "run" / "checkpoints" / "policy.pt").is_file() and (small / "run" / "run.log").is_file()
    assert "deepsocnav" in (small / "report" / "report.md").read_text()
