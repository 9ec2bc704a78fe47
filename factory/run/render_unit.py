"""Worker side of a factory run: render one work unit into a partial shard.

Each worker process builds one :class:`~factory.render.world.World` (its own PyBullet client, map and
body pool) the first time it is used, then for every unit steps through the unit's frames,
poses everyone present and renders from the eyes of the unit's own pedestrians.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from common.schemas import to_typed
from factory.dataset.samples import SCHEMA_VERSION, SampleMeta, encode_sample
from factory.dataset.shards import ShardFile, write_atomic
from factory.render.camera import CameraSpec, depth_to_mm
from factory.render.humans import HumansConfig
from factory.render.world import HumanPose, RenderOptions, World
from factory.run.units import WorkUnit
from factory.sources.population import PosedTrack, max_concurrent

if TYPE_CHECKING:
    from factory.config import FactoryConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorldSpec:
    """Everything a worker needs to build its world and encode samples (picklable).

    Attributes:
        scene: scene name (recorded in every sample).
        camera: the depth camera.
        humans: the bodies' settings.
        map_urdf: URDF of the static obstacles and authored geometry.
        ground_urdf: URDF of the ground plane (rendered analytically by the World).
        population: every pedestrian in the world, recorded or not.
        max_humans: body pool size (largest number present at once).
        rate_hz: frame grid rate.
        png_compression: zlib level of the depth PNG.
        options: how the world renders (``RenderOptions.naive()`` = rasterise everything).
    """

    scene: str
    camera: CameraSpec
    humans: HumansConfig
    map_urdf: Path
    ground_urdf: Path
    population: tuple[PosedTrack, ...]
    max_humans: int
    rate_hz: float
    png_compression: int
    options: RenderOptions = RenderOptions()
    by_key: dict[str, PosedTrack] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_key", {t.key: t for t in self.population})

    @classmethod
    def from_config(
        cls, cfg: FactoryConfig, scene: str, map_urdf: Path, ground_urdf: Path, population: Sequence[PosedTrack]
    ) -> WorldSpec:
        """The spec of a factory run (``camera``, ``humans``, ``rate_hz``, ``writer.png_compression`` of ``cfg``)."""
        return cls(
            scene=scene,
            camera=CameraSpec.from_config(cfg.camera),
            humans=to_typed(HumansConfig, cfg.humans, "humans"),
            map_urdf=map_urdf,
            ground_urdf=ground_urdf,
            population=tuple(population),
            max_humans=max_concurrent(population),
            rate_hz=float(cfg.rate_hz),
            png_compression=int(cfg.writer.png_compression),
        )


@dataclass
class UnitStats:
    """Cumulative timings of the work around rendering (CPU seconds of this process)."""

    frames: int = 0  # frames rendered
    poses_s: float = 0.0  # building each step's poses (handing them to the world: World.stats)
    to_mm_s: float = 0.0  # metres -> uint16 millimetres
    encode_s: float = 0.0  # PNG + JSON encoding
    write_s: float = 0.0  # tar writing, commit, unit record
    bytes: int = 0  # sample payload bytes written


class UnitRenderer:
    """Renders work units in one process (one PyBullet client, built once)."""

    def __init__(self, spec: WorldSpec) -> None:
        self.spec = spec
        self.stats = UnitStats()
        self.world = World(
            camera=spec.camera,
            humans_cfg=spec.humans,
            map_urdfs=(spec.map_urdf,),
            ground_urdf=spec.ground_urdf,
            max_humans=max(1, spec.max_humans),
            options=spec.options,
        )
        population = spec.population
        self._first = np.array([t.first_frame for t in population], dtype=np.int64)
        self._last = np.array([t.last_frame for t in population], dtype=np.int64)

    def close(self) -> None:
        self.world.close()

    def views(self, unit: WorkUnit) -> Iterator[tuple[int, str]]:
        """Step the world through a unit's frames: ``(frame, viewer key)``, posed for that frame.

        Frames where none of the unit's pedestrians is present are skipped. Within a frame the
        viewers come in :meth:`World.view_order` (few body show/hide changes between views; each
        view's image does not depend on the order).
        """
        spec, stats = self.spec, self.stats
        recorded = [spec.by_key[key] for key in unit.keys]
        for frame in range(unit.first_frame, unit.last_frame + 1):
            viewers = [posed.key for posed in recorded if posed.first_frame <= frame <= posed.last_frame]
            if not viewers:
                continue
            started = time.process_time()
            present = np.flatnonzero((self._first <= frame) & (self._last >= frame))
            poses = {spec.population[i].key: _pose_at(spec.population[i], frame) for i in present}
            stats.poses_s += time.process_time() - started
            self.world.set_humans(poses)  # timed in world.stats.pose_s
            for key in self.world.view_order(viewers):
                yield frame, key

    def render_frames(self, unit: WorkUnit) -> dict[str, np.ndarray]:
        """Render every frame of the unit's pedestrians.

        Returns:
            key -> (n_frames, H, W) uint16 depth millimetres, in time order.
        """
        max_range_m, stats = self.spec.camera.max_range_m, self.stats
        frames: dict[str, list[np.ndarray]] = {key: [] for key in unit.keys}
        for _, key in self.views(unit):
            depth_m = self.world.render_depth_m(key)
            started = time.process_time()
            frames[key].append(depth_to_mm(depth_m, max_range_m))
            stats.to_mm_s += time.process_time() - started
            stats.frames += 1
        return {key: np.stack(stack) for key, stack in frames.items()}

    def run(self, unit: WorkUnit, partial_dir: Path) -> dict[str, Any]:
        """Render a unit and commit ``unit-XXXXX.tar`` then its ``.json`` record (the done marker)."""
        depth_by_key = self.render_frames(unit)
        tar_path, record_path = unit_paths(partial_dir, unit.index)
        stats = self.stats
        shard = ShardFile(tar_path)
        samples = []
        try:
            for key in unit.keys:
                started = time.process_time()
                posed = self.spec.by_key[key]
                meta = trajectory_meta(self.spec, posed, depth_by_key[key])
                payloads = encode_sample(meta, depth_by_key[key], self.spec.png_compression)
                written = time.process_time()
                stats.encode_s += written - started
                shard.write_sample(key, payloads)
                size = sum(len(p) for p in payloads.values())
                samples.append(
                    {"key": key, "source": posed.track.source, "split": posed.split, "frames": meta.n_frames,
                     "bytes": size, "near_plane_frames": near_plane_frames(depth_by_key[key], self.spec.camera)}
                )
                stats.bytes += size
                stats.write_s += time.process_time() - written
            started = time.process_time()
            shard.commit()
        except BaseException:
            shard.abort()
            raise
        record = {"unit": unit.index, "keys": list(unit.keys), "samples": samples}
        write_atomic(record_path, json.dumps(record, sort_keys=True).encode())
        stats.write_s += time.process_time() - started
        return record


def near_plane_frames(depth_mm: np.ndarray, camera: CameraSpec) -> int:
    """Frames whose nearest pixel is at the near plane (``camera.near_m``, 50 mm): something, usually
    another person, touches the camera. Real annotation (Hotel has people 0.18-0.27 m apart), not a
    bug, but worth a count for whoever filters training data.

    Args:
        depth_mm: (n_frames, H, W) uint16 millimetres.
    """
    near_mm = round(camera.near_m * 1000.0)
    return int(np.count_nonzero(depth_mm.reshape(len(depth_mm), -1).min(axis=1) <= near_mm))


def unit_paths(partial_dir: Path, index: int) -> tuple[Path, Path]:
    """Partial tar and completion record of a unit."""
    return partial_dir / f"unit-{index:05d}.tar", partial_dir / f"unit-{index:05d}.json"


def _pose_at(posed: PosedTrack, frame: int) -> HumanPose:
    i = frame - posed.first_frame
    x, y = posed.track.positions_m[i]
    return HumanPose(
        x_m=float(x), y_m=float(y), heading_rad=float(posed.headings_rad[i]),
        gait_phase_rad=float(posed.gait_phase_rad[i]), walking=bool(posed.walking[i]),
    )


def trajectory_meta(spec: WorldSpec, posed: PosedTrack, depth_mm: np.ndarray) -> SampleMeta:
    """The ``meta.json`` record of one trajectory (schema in :mod:`factory.dataset.samples`)."""
    track, cam = posed.track, spec.camera
    n = len(track)
    if depth_mm.shape[0] != n:
        raise RuntimeError(f"{posed.key}: rendered {depth_mm.shape[0]} frames for a {n}-frame track")
    return SampleMeta(
        schema=SCHEMA_VERSION,
        scene=spec.scene,
        source=track.source,
        split=posed.split,
        ped_id=int(track.ped_id),
        group_id=int(track.group_id),
        goal_m=(float(track.goal_m[0]), float(track.goal_m[1])),
        outcome=posed.outcome,
        rate_hz=float(spec.rate_hz),
        n_frames=n,
        width_px=cam.width_px,
        height_px=cam.height_px,
        hfov_deg=float(cam.hfov_deg),
        max_range_m=float(cam.max_range_m),
        eye_height_m=float(cam.eye_height_m),
        frame=np.asarray(track.frames, dtype=np.int64),
        t_s=np.asarray(track.times_s, dtype=np.float64),
        x_m=track.positions_m[:, 0],
        y_m=track.positions_m[:, 1],
        vx_mps=track.velocities_mps[:, 0],
        vy_mps=track.velocities_mps[:, 1],
        heading_rad=posed.headings_rad,
        min_depth_m=depth_mm.reshape(n, -1).min(axis=1) / 1000.0,
    )


# ---- process-pool plumbing: one renderer per worker process --------------------------------------
_RENDERER: UnitRenderer | None = None


def init_worker(spec: WorldSpec) -> None:
    """Process-pool initializer: build this process's world once."""
    global _RENDERER
    from common.logs import configure_worker_logging

    configure_worker_logging()
    _RENDERER = UnitRenderer(spec)


def run_unit_in_worker(unit: WorkUnit, partial_dir: Path) -> dict[str, Any]:
    """Process-pool task: render one unit with this process's world."""
    if _RENDERER is None:
        raise RuntimeError("worker not initialised")
    return _RENDERER.run(unit, partial_dir)


def run_units_inline(spec: WorldSpec, units: Sequence[WorkUnit], partial_dir: Path):
    """Yield records of units rendered in this process (workers=1, no pool overhead)."""
    renderer = UnitRenderer(spec)
    try:
        for unit in units:
            yield unit, renderer.run(unit, partial_dir)
    finally:
        renderer.close()
