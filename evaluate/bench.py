"""The evaluator's row of ``python -m bench.run`` (bench/pending.py): closed-loop control steps/s.

A real evaluation (``run_evaluation``: PyBullet scene, replayed crowd, metrics, report files) of the
baseline policies on the first test-split episodes of Hotel, in one process, on a Hotel dataset the
factory renders for it first (one recorded pedestrian: the evaluator replays the whole scene from
the raw tracks the dataset names); steps/s per core is control steps (10 Hz) per process CPU
second of the episodes. DeepSocNav's rate depends on a checkpoint; it is in the throughput table of
every report (see docs/results/).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from common.paths import compose_config
from evaluate.config import register_configs
from evaluate.evaluation import run_evaluation
from factory.config import register_configs as register_factory_configs
from factory.run.pipeline import run_factory

POLICIES = ("gt", "cv", "orca", "sfm")


def bench_suite_rows(quick: bool) -> list[tuple[str, float, str]]:
    """(metric, value, note) rows: evaluator steps/s per core for each baseline policy."""
    episodes = 2 if quick else 12
    camera = ["camera.width_px=64", "camera.height_px=48"] if quick else []
    register_factory_configs()
    register_configs()
    with tempfile.TemporaryDirectory(prefix="bench-evaluate-") as tmp:
        run_factory(compose_config("factory", ["+scene=hotel", "select.max_pedestrians=1", "progress=false",
                                               f"out_dir={Path(tmp) / 'hotel-real'}", *camera]))
        cfg = compose_config("evaluate", [
            f"policies=[{','.join(POLICIES)}]", f"datasets.root={tmp}", "datasets.names=[hotel-real]",
            f"episodes.max_episodes={episodes}", "report.videos=0", "progress=false", "workers=1", *camera,
        ])
        result = run_evaluation(cfg, Path(tmp) / "report")
    rows = []
    for policy in POLICIES:
        mine = [r for r in result.records if r.policy == policy]
        steps = sum(len(r.positions_m) - 1 for r in mine)
        cpu_s = sum(r.cpu_s for r in mine)
        note = f"{len(mine)} Hotel test episodes, {steps} steps, {cfg.camera.width_px}x{cfg.camera.height_px}"
        rows.append((f"evaluator steps/s per core, {policy}", steps / cpu_s if cpu_s > 0 else float("nan"), note))
    return rows
