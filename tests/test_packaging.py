"""A regular install runs every entry point from any directory, with conf/ and scenes/ as installed data.

``pyproject.toml`` lists the code packages and maps ``conf/`` and ``scenes/`` to ``common/data/``,
where :mod:`common.paths` finds them when no checkout is around the package. The second test
builds the wheel ``pip install .`` would build (an isolated build: pip fetches setuptools, as for
a user), installs it into a fresh virtual environment (with this environment's packages visible,
so torch is not installed again) inside an unrelated git repository, and runs the entry points
from a directory of that repository, as console scripts and with ``python -m`` (~25 s).
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import tomllib
from pathlib import Path

from common.paths import REPO_ROOT

CODE_ROOTS = ("bench", "common", "crowd", "evaluate", "factory", "train")
_NOT_SOURCE = (".git", ".venv", "outputs", "multirun", ".cache", "build", "dist", "*.egg-info", "__pycache__")


def test_pyproject_lists_every_package_and_maps_the_data() -> None:
    setuptools = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    found = {
        ".".join(init.parent.relative_to(REPO_ROOT).parts)
        for root in CODE_ROOTS
        for init in (REPO_ROOT / root).rglob("__init__.py")
    }
    data = {"common.data.conf": "conf", "common.data.scenes": "scenes"}
    assert listed == found | set(data), "a package missing from (or stale in) pyproject.toml's packages"
    assert setuptools["package-dir"] == data
    for name, folder in data.items():
        root, patterns = REPO_ROOT / folder, setuptools["package-data"][name]
        files = {p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
        packaged = {p for pattern in patterns for p in root.glob(pattern)}
        assert files and files <= packaged, f"{folder}/ files the wheel would leave out: {sorted(files - packaged)}"


def _run(python: Path, args: list[str], cwd: Path, env: dict[str, str]) -> str:
    """Run ``python args...``, or the console script ``args[0]`` of python's venv when it starts with ``socnav-``."""
    command = [str(python.parent / args[0]), *args[1:]] if args[0].startswith("socnav-") else [str(python), *args]
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(args)} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    return done.stdout + done.stderr


def _install_wheel(tmp_path: Path, home: Path) -> Path:
    """Build the wheel from a copy of the tree, install it into ``home/venv``; the venv's python."""
    source = tmp_path / "source"
    shutil.copytree(REPO_ROOT, source, ignore=shutil.ignore_patterns(*_NOT_SOURCE))
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), str(source)],
                   check=True, capture_output=True, timeout=600)
    (wheel,) = dist.glob("socnav_factory-*.whl")
    venv = home / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    # This environment's site-packages after the venv's own: torch & co. without a reinstall, while
    # the installed wheel comes first (a .pth line adds a path; it does not run this environment's
    # editable-install hooks).
    (purelib / "outer-site-packages.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                    "--quiet", str(wheel)], check=True, capture_output=True, timeout=600)
    return python


def test_installed_wheel_runs_every_entry_point_from_anywhere(tmp_path: Path, data_root: Path) -> None:
    home = tmp_path / "unrelated-repo"  # the venv sits in someone else's git repository
    work = home / "work"
    work.mkdir(parents=True)
    git = ["git", "-C", str(home), "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "commit", "-q", "--allow-empty", "-m", "unrelated"], check=True)
    python = _install_wheel(tmp_path, home)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(SOCNAV_DATA_ROOT=str(data_root), SOCNAV_CACHE_DIR=str(tmp_path / "cache"))

    where = json.loads(_run(python, ["-c", (
        "import json, common.paths as p, factory, train.trainer, evaluate.evaluation; "
        "print(json.dumps([p.IN_CHECKOUT, str(p.CONF_DIR), str(p.SCENES_DIR), factory.__file__]))")], work, env))
    in_checkout, conf_dir, scenes_dir, factory_file = where
    site_dir = Path(factory_file).parents[1]
    assert in_checkout is False and site_dir.is_relative_to(home / "venv")
    assert Path(conf_dir) == site_dir / "common" / "data" / "conf" and (Path(scenes_dir) / "hotel").is_dir()

    tiny = ["camera.width_px=32", "camera.height_px=24", "progress=false"]
    _run(python, ["socnav-factory", "+scene=hotel", "select.max_pedestrians=1", *tiny, "out_dir=ds"], work, env)
    manifest = json.loads((work / "ds" / "manifest.json").read_text())
    assert manifest["pedestrians"] == 1
    assert manifest["code_version"] == "0.1.0", "the package version, not the enclosing repository's commit"
    _run(python, ["-m", "factory.check", "ds"], work, env)
    _run(python, ["socnav-check", "ds"], work, env)
    assert "biwi hotel" in _run(python, ["socnav-stats", "ds", "--biwi", "hotel"], work, env)
    assert "biwi hotel" in _run(python, ["-m", "factory.stats", "ds", "--biwi", "hotel"], work, env)
    _run(python, ["socnav-preview", "+scene=hotel", *tiny, "preview.count=1", "out_dir=preview"], work, env)
    assert sorted(p.name for p in (work / "preview").iterdir()) == ["hotel_depth_strip.png", "hotel_top.png"]
    for app, key in (("train", "stages:"), ("evaluate", "episodes:")):
        assert key in _run(python, ["-m", f"{app}.run", "--cfg", "job"], work, env)
        assert key in _run(python, [f"socnav-{app}", "--cfg", "job"], work, env)
    _run(python, ["-m", "factory.run", "+scene=hotel", "select.max_pedestrians=1", *tiny, "out_dir=ds"], work, env)
    log_dir = work / "outputs" / "logs"
    assert sorted(p.name for p in (work / "outputs").iterdir()) == ["logs"], "one log place, no dir per call"
    assert sorted(p.name for p in log_dir.iterdir()) == ["factory.log"]
    assert log_dir.joinpath("factory.log").read_text().count("already complete") == 1, "appended, run after run"
    for script, typed, offered in (("socnav-factory", "+sc", "+scene="), ("socnav-train", "preset=p", "preset=paper"),
                                   ("socnav-evaluate", "episodes.max_e", "episodes.max_episodes=")):
        assert _bash_completion(python.parent, script, typed, work, env) == [offered]


def _bash_completion(bin_dir: Path, script: str, typed: str, cwd: Path, env: dict[str, str]) -> list[str]:
    """What bash offers for ``<script> <typed><TAB>`` once Hydra's completion is installed as documented
    (``eval "$(<script> -sc install=bash)"``), run in a real bash with the console scripts on PATH."""
    line = f"{script} {typed}"
    program = (f'eval "$({script} -sc install=bash)"; COMP_LINE={line!r}; COMP_POINT=${{#COMP_LINE}}; '
               'COMP_CWORD=1; hydra_bash_completion; printf "%s\\n" "${COMPREPLY[@]}"')
    done = subprocess.run(["bash", "-c", program], cwd=cwd, env={**env, "PATH": f"{bin_dir}:{env['PATH']}"},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()
