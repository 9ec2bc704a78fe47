"""``run_factory`` end to end: 1 vs 2 workers on the same slice, and full-scene runs.

Both go through the real entry point (config composition, population, units, worker processes,
shards, manifest), so they include everything a user waits for. The full-scene benchmark also
renders the same frames with the bare TinyRenderer loop (naive world, full frames) in as many
processes as the run had workers: the ceiling issue 3 compares against.
"""

from __future__ import annotations

import multiprocessing
import resource
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

from bench.report import Section, table
from bench.workloads import Workload, compose_config, scene_replay
from factory.render.world import RenderOptions
from factory.run.pipeline import FactoryReport, run_factory
from factory.run.render_unit import UnitRenderer, WorldSpec
from factory.run.units import WorkUnit


@dataclass(frozen=True)
class Run:
    """One ``run_factory`` call.

    Attributes:
        label: row label.
        workers: worker processes.
        report: what ``run_factory`` returned (wall time, frames, bytes...).
        cpu_s: CPU seconds of this process and of the (finished) worker processes during the run.
    """

    label: str
    workers: int
    report: FactoryReport
    cpu_s: float

    @property
    def fps(self) -> float:
        return self.report.frames_per_s

    @property
    def per_core_fps(self) -> float:
        return self.report.rendered_frames / self.cpu_s

    @property
    def kb_per_frame(self) -> float:
        return self.report.bytes / max(self.report.frames, 1) / 1e3


def factory_run(overrides: Sequence[str], workers: int, label: str) -> Run:
    """``run_factory`` into a fresh temporary out_dir (removed afterwards)."""
    with tempfile.TemporaryDirectory(prefix="bench-run-") as tmp:
        cfg = compose_config([*overrides, f"workers={workers}", f"out_dir={Path(tmp) / 'ds'}", "progress=false"])
        cpu0 = _cpu_s()
        report = run_factory(cfg)  # the worker pool is joined on return, so its CPU time is counted
        return Run(label, workers, report, _cpu_s() - cpu0)


def _cpu_s() -> float:
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def scaling_section(overrides: Sequence[str]) -> Section:
    """workers=1 then workers=2 on the same slice."""
    runs = [factory_run(overrides, w, f"workers={w}") for w in (1, 2)]
    rows = [[r.label, r.report.rendered_frames, r.report.wall_s, r.fps, r.fps / runs[0].fps, r.cpu_s,
             r.per_core_fps, r.kb_per_frame] for r in runs]  # fmt: skip
    body = [f"Slice: `{' '.join(overrides)}` (the same units for both runs).", ""]
    body += table(["run", "frames", "wall s", "frames/s (wall)", "x workers=1 (wall)", "CPU s", "frames/s per core",
                   "KB/frame"], rows)  # fmt: skip
    body += ["", "Wall-clock speed-up needs two idle cores (see the load average); CPU seconds show the cost of the "
             "second worker (its own process start, imports and world, ~1-2 s) independently of the load."]
    return Section("scaling", "Scaling: run_factory with 1 and 2 workers", tuple(body))


def full_section(scenes: Sequence[str], workers: int, camera: Sequence[str]) -> Section:
    """Full replays with ``workers`` workers, plus the bare naive loop over the first scene's frames."""
    runs = [factory_run([f"+scene={s}", *camera], workers, s) for s in scenes]
    views, call_cpu_s, call_wall_s = bare_ceiling(scene_replay(scenes[0], None, camera), workers)
    ceiling = views / call_cpu_s
    rows = [[r.label, r.report.pedestrians, r.report.rendered_frames, r.report.wall_s, r.fps, r.per_core_fps,
             r.kb_per_frame] for r in runs]  # fmt: skip
    total_s = sum(r.report.wall_s for r in runs)
    body = table(["scene", "pedestrians", "frames", "wall s", "frames/s (wall)", "frames/s per core", "KB/frame"], rows)
    body += ["", f"Total wall time {total_s / 60:.1f} min ({' + '.join(scenes)}, workers={workers}).", "",
             f"Bare TinyRenderer loop over the same {views} {scenes[0]} frames (naive world: full frames, every "
             f"body, map and ground rasterised; only the `getCameraImage` calls timed, {workers} processes): "
             f"{ceiling:.1f} frames/s per core ({views / (call_wall_s / workers):.0f} frames/s wall). The factory "
             f"run of {scenes[0]} reached {runs[0].per_core_fps / ceiling:.0%} of it per core."]  # fmt: skip
    return Section("full", f"Full runs: {', '.join(scenes)}", tuple(body))


def bare_ceiling(workload: Workload, workers: int) -> tuple[int, float, float]:
    """The bare naive loop over all the workload's units on ``workers`` processes.

    Only the ``getCameraImage`` calls are timed (posing is not).

    Returns:
        (views, CPU seconds of the calls, wall seconds of the calls), summed over processes.
    """
    spec = replace(workload.spec, options=RenderOptions.naive())
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init, initargs=(spec,)) as pool:
        done = list(pool.map(_bare_unit, workload.units))
    return sum(d[0] for d in done), sum(d[1] for d in done), sum(d[2] for d in done)


_RENDERER: UnitRenderer | None = None


def _init(spec: WorldSpec) -> None:
    global _RENDERER
    _RENDERER = UnitRenderer(spec)


def _bare_unit(unit: WorkUnit) -> tuple[int, float, float]:
    from bench.render import bare_loop

    assert _RENDERER is not None
    return bare_loop(_RENDERER, unit)
