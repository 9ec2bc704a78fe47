"""``run_factory(cfg)``: a scene's tracks in, WebDataset shards and a manifest out.

Order of work, so bad input never leaves half-written output: validate the config, read every
input (tracks, map, geometry), build the population and plan the units — all before ``out_dir`` is
touched; then render the units (resuming completed ones), assemble the shards, write the manifest
last, and remove the partial state. A remote ``out_dir`` (an fsspec URL) is checked first, the
dataset made in a local staging directory the same way, then published (:mod:`factory.dataset.publish`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from common.errors import ConfigError, FactoryError
from common.paths import resolve_data_root
from common.schemas import to_typed
from common.storage import is_remote
from factory.config import EXECUTION_KEYS, RayConfig, SyntheticConfig, validate_factory_config
from factory.dataset.assemble import assemble_shards
from factory.dataset.manifest import MANIFEST_NAME, build_manifest, code_version, manifest_bytes, read_manifest
from factory.dataset.outdir import (
    PARTIAL_DIR,
    OutDirState,
    crash_point,
    exclusive_out_dir,
    prepare_out_dir,
    remove_stale_temporaries,
)
from factory.dataset.publish import finish_complete, prepare_remote, publish, staging_dir
from factory.dataset.samples import sample_key
from factory.dataset.shards import write_atomic
from factory.render.humans import HumansConfig
from factory.run.executors import run_local
from factory.run.render_unit import WorldSpec, unit_paths
from factory.run.units import WorkUnit, plan_units
from factory.scene.load import Scene, load_scene
from factory.sources.population import PosedTrack, pose_track, split_of
from factory.sources.tracks import resample_tracks

log = logging.getLogger(__name__)


@dataclass
class FactoryReport:
    """What a run did (printed as the final summary, returned to callers and tests)."""

    out_dir: Path | str  # a local path, or the URL of a remote out_dir
    state: str
    pedestrians: int = 0
    frames: int = 0
    shards: int = 0
    bytes: int = 0
    wall_s: float = 0.0
    rendered_frames: int = 0
    resumed_units: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    outside_map: int = 0
    near_plane_frames: int = 0  # frames whose nearest pixel is at camera.near_m (render_unit.near_plane_frames)

    @property
    def frames_per_s(self) -> float:
        return self.rendered_frames / self.wall_s if self.wall_s > 0 else 0.0

    def summary(self) -> str:
        skipped = ", ".join(f"{n} {why}" for why, n in sorted(self.skipped.items())) or "none"
        return (
            f"{self.state}: {self.pedestrians} pedestrians, {self.frames} frames in {self.shards} shards "
            f"({self.bytes / 1e6:.1f} MB, {self.bytes / max(self.frames, 1) / 1e3:.1f} KB/frame); "
            f"rendered {self.rendered_frames} frames in {self.wall_s:.1f} s ({self.frames_per_s:.1f} frames/s); "
            f"resumed units: {self.resumed_units}; skipped pedestrians: {skipped}; "
            f"tracks leaving the map: {self.outside_map}; frames at the camera's near plane: {self.near_plane_frames}; "
            f"output: {self.out_dir}"
        )


def content_config(cfg: DictConfig) -> dict[str, Any]:
    """The resolved config minus execution-only keys (what the dataset's bytes depend on)."""
    tree = OmegaConf.to_container(cfg, resolve=True)
    for key in EXECUTION_KEYS:
        tree.pop(key, None)
    return tree


def resolve_out_dir(cfg: DictConfig) -> Path | str:
    """``out_dir`` as an absolute path (a URL as given, without a trailing slash); default
    ``outputs/datasets/<scene>-<agents>`` in the cwd."""
    if is_remote(cfg.out_dir):
        return cfg.out_dir.rstrip("/")
    chosen = cfg.out_dir or f"outputs/datasets/{cfg.scene.name}-{cfg.agents}"
    return Path(chosen).expanduser().resolve()


def build_population(cfg: DictConfig, scene: Scene) -> tuple[list[PosedTrack], list[PosedTrack], dict[str, int]]:
    """Resample and pose every real track; choose the recorded ones.

    Returns:
        (everyone in the world, the recorded subset in output order, skipped reason -> count).
    """
    resampled = resample_tracks(scene.tracks, cfg.rate_hz)
    skipped = dict(resampled.skipped)
    humans = to_typed(HumansConfig, cfg.humans, "humans")
    world: list[PosedTrack] = []
    for grid in resampled.tracks:
        split = split_of(scene.name, grid.source, grid.ped_id, cfg.seed, cfg.test_fraction)
        world.append(pose_track(sample_key(scene.name, grid.source, grid.ped_id), grid, humans, split))
    if cfg.agents in ("synthetic", "mixed"):
        from factory.synthetic.agents import synthetic_population

        synthetic = synthetic_population(
            to_typed(SyntheticConfig, cfg.synthetic, "synthetic"), humans, scene, rate_hz=float(cfg.rate_hz),
            seed=int(cfg.seed), test_fraction=float(cfg.test_fraction), replayed=world if cfg.agents == "mixed" else [],
        )
        world = (world if cfg.agents == "mixed" else []) + synthetic
        recorded = synthetic if cfg.agents == "synthetic" else world
    else:
        recorded = world
    return world, _select(cfg, recorded), skipped


RECORDED_SOURCES: Final = {"real": ("real",), "synthetic": ("synthetic",), "mixed": ("real", "synthetic")}


def _select(cfg: DictConfig, recorded: list[PosedTrack]) -> list[PosedTrack]:
    """The recorded trajectories ``select`` chooses (:class:`~factory.config.SelectConfig`), in recorded
    order; choosing none is an error, not an empty dataset."""
    limit = cfg.select.max_pedestrians
    source = OmegaConf.select(cfg, "select.source")  # absent from the configs of older datasets' manifests
    sources = RECORDED_SOURCES[cfg.agents]
    if limit is not None and limit < 1:
        raise ConfigError("select.max_pedestrians", f"must be >= 1 (or null for all), got {limit}")
    if source is not None and source not in sources:
        raise ConfigError("select.source", f"agents={cfg.agents} records {' and '.join(sources)} trajectories, "
                          f"not {source!r} (null: all of them)")
    keys: set[str] = set()
    picked = []
    for name in [source] if source is not None else sources:
        mine = [t for t in recorded if t.track.source == name]
        if cfg.select.ped_ids is not None:
            mine = [t for t in mine if t.track.ped_id in set(cfg.select.ped_ids)]
        mine = mine if limit is None else mine[:limit]
        keys.update(t.key for t in mine)
        picked.append(f"{len(mine)} {name}")
    if cfg.select.ped_ids is not None and not keys:
        wanted = sorted(set(cfg.select.ped_ids))
        shown = ", ".join(map(str, wanted[:5])) + (" ..." if len(wanted) > 5 else "")
        raise ConfigError("select.ped_ids", f"no usable {' or '.join([source] if source else sources)} trajectory "
                          f"of scene {cfg.scene.name} has one of the ids [{shown}]")
    if not keys:
        raise FactoryError(f"scene {cfg.scene.name}: nothing to render (no usable {cfg.agents} trajectory)")
    if len(sources) > 1 and (limit is not None or cfg.select.ped_ids is not None or source is not None):
        level = logging.WARNING if any(p.startswith("0 ") for p in picked) else logging.INFO
        log.log(level, "select: recording %s trajectories (ids and max_pedestrians apply to each source; "
                "select.source=real|synthetic records one)", " + ".join(picked))
    return [t for t in recorded if t.key in keys]


def count_outside_map(scene: Scene, tracks: list[PosedTrack]) -> int:
    """Trajectories with any point outside the map bounds or inside an obstacle (warned, kept)."""
    outside = 0
    for posed in tracks:
        xy = posed.track.positions_m
        if not np.all(scene.obstacles.inside_bounds(xy)) or np.any(scene.obstacles.contains(xy)):
            outside += 1
    return outside


def _completed_units(partial_dir: Path, units: list[WorkUnit]) -> dict[int, dict[str, Any]]:
    done = {}
    for unit in units:
        tar_path, record_path = unit_paths(partial_dir, unit.index)
        if tar_path.is_file() and record_path.is_file():
            record = json.loads(record_path.read_text())
            if record.get("keys") == list(unit.keys):
                done[unit.index] = record
    return done


def run_factory(cfg: DictConfig) -> FactoryReport:
    """Render a scene's pedestrians into ``out_dir`` (see module docstring)."""
    started = time.perf_counter()
    validate_factory_config(cfg)
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    world, recorded, skipped = build_population(cfg, scene)
    outside = count_outside_map(scene, world)
    if outside:
        log.warning("%d of %d trajectories leave the map bounds or cross an obstacle (kept)", outside, len(world))
    units = plan_units(recorded, cfg.unit_size)
    target = resolve_out_dir(cfg)
    fingerprint = {"config": content_config(cfg), "code_version": code_version()}
    report = FactoryReport(out_dir=target, state="", skipped=skipped, outside_map=outside)
    if not is_remote(target):
        with exclusive_out_dir(target):
            return _make_dataset(cfg, scene, world, units, target, fingerprint, report, started)
    staging = staging_dir(cfg.staging_dir, target)
    where = f"{target} (staged in {staging})"
    with exclusive_out_dir(staging, where):  # this machine's runs into one URL share its staging dir
        if prepare_remote(target, fingerprint, cfg.overwrite) is OutDirState.COMPLETE:
            finish_complete(target, staging)
            report.state = "already complete"
            return _fill_from_manifest(report, read_manifest(target), started)
        _make_dataset(cfg, scene, world, units, staging, fingerprint, report, started, where)
        if report.state == "already complete":  # a run killed while publishing: its staged dataset is whole
            report.state = "resumed"
        publish(staging, target, fingerprint)
    report.out_dir = target
    report.wall_s = time.perf_counter() - started
    return report


def _make_dataset(
    cfg: DictConfig, scene: Scene, world: list[PosedTrack], units: list[WorkUnit], out_dir: Path,
    fingerprint: dict[str, Any], report: FactoryReport, started: float, where: str | None = None,
) -> FactoryReport:
    """Render, resume or recognise the dataset in the local ``out_dir`` (``report`` filled in)."""
    state = prepare_out_dir(out_dir, fingerprint, cfg.overwrite, where)
    report.out_dir, report.state = out_dir, state.value
    partial_dir = out_dir / PARTIAL_DIR
    if state is OutDirState.COMPLETE:
        if partial_dir.exists():  # a run killed after writing its manifest, before its clean-up
            shutil.rmtree(partial_dir)
        report.state = "already complete"
        return _fill_from_manifest(report, read_manifest(out_dir), started)
    partial_dir.mkdir(exist_ok=True)
    remove_stale_temporaries(out_dir)
    records = _completed_units(partial_dir, units)
    report.resumed_units = len(records)
    spec = WorldSpec.from_config(cfg, scene.name, scene.map_urdf, scene.ground_urdf, world)
    _render_units(cfg, spec, units, records, partial_dir, report)
    parts = [(unit_paths(partial_dir, u.index)[0], records[u.index]) for u in units]
    try:
        shards = assemble_shards(out_dir, scene.name, parts, cfg.writer.maxcount, cfg.writer.maxsize)
        near = sum(sample["near_plane_frames"] for record in records.values() for sample in record["samples"])
        warnings = {"trajectories_leaving_map": report.outside_map, "frames_at_near_plane": near}
        manifest = build_manifest(fingerprint["config"], scene.inputs, shards, report.skipped, warnings)
        crash_point("manifest")
        write_atomic(out_dir / MANIFEST_NAME, manifest_bytes(manifest))
    except OSError as exc:  # a full disk, a quota: the rendered units are kept in .partial/
        raise FactoryError(f"out_dir {where or out_dir}: cannot write the shards ({exc.strerror or exc}); the "
                           f"{len(units)} rendered units are kept: make room and run the same command again to "
                           "finish") from None
    crash_point("cleanup")
    shutil.rmtree(partial_dir)
    report.state = "resumed" if report.resumed_units else "written"
    return _fill_from_manifest(report, manifest, started)


def _render_units(
    cfg: DictConfig, spec: WorldSpec, units: list[WorkUnit], records: dict[int, dict[str, Any]], partial_dir: Path,
    report: FactoryReport,
) -> None:
    """Render the units that have no record yet (records and ``report.rendered_frames`` filled in)."""
    todo = [u for u in units if u.index not in records]
    total = sum(u.n_frames for u in units)
    with tqdm(total=total, unit="frame", desc=f"{spec.scene} depth", disable=not cfg.progress,
              initial=total - sum(u.n_frames for u in todo), dynamic_ncols=True) as bar:
        if cfg.executor == "ray":
            from factory.run.executors_ray import run_ray  # optional extra: pip install '.[ray]'

            results = run_ray(spec, todo, partial_dir, to_typed(RayConfig, cfg.ray, "ray"))
        else:
            results = run_local(spec, todo, partial_dir, cfg.workers)
        with contextlib.closing(results):  # an exception here (Ctrl-C) stops the workers at once
            for unit, record in results:
                records[unit.index] = record
                report.rendered_frames += unit.n_frames
                bar.update(unit.n_frames)
                crash_point("unit")  # test hook (factory.dataset.outdir): this unit's tar and record are committed


def _fill_from_manifest(report: FactoryReport, manifest: dict[str, Any], started: float) -> FactoryReport:
    totals = manifest["totals"]
    report.pedestrians = totals["samples"]
    report.frames = totals["frames"]
    report.bytes = totals["bytes"]
    report.shards = len(manifest["shards"])
    report.skipped = manifest.get("skipped", report.skipped)
    report.near_plane_frames = manifest["warnings"]["frames_at_near_plane"]
    report.wall_s = time.perf_counter() - started
    return report
