"""Bare TinyRenderer loop vs naive factory vs optimised factory, on the same frames, in one run.

Modes (each has its own :class:`~factory.run.render_unit.UnitRenderer`, built before timing):

``bare TinyRenderer, naive world``
    Only the ``getCameraImage`` calls of the naive factory (full frames, every body shown, map
    and ground rasterised), timed alone: the ceiling of the renderer for these frames.
``naive factory``
    ``UnitRenderer.run`` with ``RenderOptions.naive()``: render, encode and write each unit.
``optimised factory``
    ``UnitRenderer.run`` with the default ``RenderOptions``.
``bare TinyRenderer, optimised calls``
    Only the (cropped, or skipped) ``getCameraImage`` calls the optimised factory makes.

Units are interleaved across modes (unit 1 in every mode, then unit 2...), so a change of
machine load during the run affects every mode alike.
"""

from __future__ import annotations

import copy
import dataclasses
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from bench.report import Section, table
from bench.workloads import Workload, mean_in_view
from common.quiet import quiet_fds
from factory.render.world import RenderOptions
from factory.run.render_unit import UnitRenderer
from factory.run.units import WorkUnit

with quiet_fds(stdout=True, stderr=True):
    import pybullet as pb

STAGES = ("pose", "static", "render", "to_mm", "encode", "write")


@dataclass
class ModeResult:
    """Totals of one mode over a workload (CPU seconds of this process; wall seconds)."""

    label: str
    frames: int = 0
    cpu_s: float = 0.0
    wall_s: float = 0.0
    bytes: int = 0
    raster_px: int = 0
    stages_s: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))

    @property
    def per_core_fps(self) -> float:
        return self.frames / self.cpu_s if self.cpu_s > 0 else float("nan")

    @property
    def wall_fps(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else float("nan")


def bare_loop(renderer: UnitRenderer, unit: WorkUnit) -> tuple[int, float, float]:
    """Time only the ``getCameraImage`` calls a renderer's world makes for a unit's views.

    Returns:
        (views, CPU seconds, wall seconds) of the calls alone.
    """
    world, views, cpu_s, wall_s = renderer.world, 0, 0.0, 0.0
    for _, key in renderer.views(unit):
        views += 1
        pose = world.humans.pose(key)
        call = world.prepare_view(pose.x_m, pose.y_m, pose.heading_rad, hide_key=key)
        if call is None:
            continue
        w = call.window
        cpu0, wall0 = time.process_time(), time.perf_counter()
        pb.getCameraImage(w.width_px, w.height_px, call.view_matrix, call.projection_matrix, shadow=0,
                          flags=pb.ER_NO_SEGMENTATION_MASK, renderer=pb.ER_TINY_RENDERER,
                          physicsClientId=world.client_id)  # fmt: skip
        cpu_s += time.process_time() - cpu0
        wall_s += time.perf_counter() - wall0
    return views, cpu_s, wall_s


def factory_unit(renderer: UnitRenderer, unit: WorkUnit, partial_dir: Path, result: ModeResult) -> None:
    """Run one unit end to end (render, encode, write) and add its totals and stages to ``result``."""
    world_before, unit_before = copy.copy(renderer.world.stats), copy.copy(renderer.stats)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    renderer.run(unit, partial_dir)
    result.cpu_s += time.process_time() - cpu0
    result.wall_s += time.perf_counter() - wall0
    w = _delta(renderer.world.stats, world_before)
    u = _delta(renderer.stats, unit_before)
    result.frames += u.frames
    result.bytes += u.bytes
    result.raster_px += w.raster_px
    for stage, seconds in zip(STAGES, (u.poses_s + w.pose_s, w.static_s, w.raster_s, u.to_mm_s, u.encode_s, u.write_s)):
        result.stages_s[stage] += seconds


def compare(workload: Workload) -> list[ModeResult]:
    """Run the four modes over the workload's units, interleaved unit by unit."""
    naive = UnitRenderer(replace(workload.spec, options=RenderOptions.naive()))
    fast = UnitRenderer(replace(workload.spec, options=RenderOptions()))
    results = [ModeResult(label) for label in
               ("bare TinyRenderer, naive world", "naive factory", "optimised factory", "bare TinyRenderer, optimised calls")]  # fmt: skip
    try:
        with tempfile.TemporaryDirectory(prefix="bench-render-") as tmp:
            for unit in workload.units:
                _add_bare(results[0], *bare_loop(naive, unit))
                factory_unit(naive, unit, Path(tmp), results[1])
                factory_unit(fast, unit, Path(tmp), results[2])
                _add_bare(results[3], *bare_loop(fast, unit))
    finally:
        naive.close()
        fast.close()
    return results


def section(name: str, workload: Workload, results: Sequence[ModeResult]) -> Section:
    """The report section of one workload: throughput table, per-stage table, notes."""
    ceiling, naive, fast, fast_calls = results
    rows = []
    for r in results:
        rows.append([r.label, r.frames, r.per_core_fps, 1e3 * r.cpu_s / max(r.frames, 1), r.wall_fps,
                     r.per_core_fps / naive.per_core_fps, r.per_core_fps / ceiling.per_core_fps])  # fmt: skip
    body = [f"Workload: {workload.description}; mean pedestrians inside a viewer's frustum "
            f"and range: {mean_in_view(workload):.1f}.", ""]  # fmt: skip
    body += table(["mode", "frames", "frames/s per core", "ms/frame (CPU)", "frames/s (wall)", "x naive factory",
                   "x bare naive loop"], rows)  # fmt: skip
    body += ["", "Per frame, CPU ms (pose = building poses, showing/hiding and moving bodies; static = numpy "
             "depth of map and ground; render = TinyRenderer + z-buffer linearisation + composite):", ""]
    stage_rows = []
    for r in (naive, fast):
        per = {k: 1e3 * v / max(r.frames, 1) for k, v in r.stages_s.items()}
        other = 1e3 * r.cpu_s / max(r.frames, 1) - sum(per.values())
        stage_rows.append([r.label, *(per[k] for k in STAGES), other, r.raster_px / max(r.frames, 1) / 1e3,
                           r.bytes / max(r.frames, 1) / 1e3])  # fmt: skip
    body += table(["mode", *STAGES, "other", "kpx rasterised", "KB/frame"], stage_rows)
    body += ["", f"Optimised factory = {fast.per_core_fps / ceiling.per_core_fps:.0%} of the bare naive loop's "
             f"frames/s and {fast.per_core_fps / fast_calls.per_core_fps:.0%} of the bare loop of its own "
             "(cropped) TinyRenderer calls."]  # fmt: skip
    return Section(name, f"Rendering: {workload.name}", tuple(body))


def _add_bare(result: ModeResult, views: int, cpu_s: float, wall_s: float) -> None:
    result.frames += views
    result.cpu_s += cpu_s
    result.wall_s += wall_s
    result.stages_s["render"] += cpu_s


def _delta(after: object, before: object) -> object:
    """Field-wise ``after - before`` of two stats dataclasses of the same type."""
    fields = {f.name: getattr(after, f.name) - getattr(before, f.name) for f in dataclasses.fields(after)}
    return type(after)(**fields)
