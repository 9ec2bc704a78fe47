"""``python -m factory.stats <dataset dir> [...] [--biwi hotel eth] [--check]``: trajectory statistics.

One column per (dataset, source) — a mixed dataset gives a ``real`` and a ``synthetic`` column —
plus, with ``--biwi``, one per BIWI scene computed straight from its raw ``obsmat.txt`` (resampled
to the factory's 10 Hz grid as a real run would be), for the side-by-side. Only ``meta.json``
members are read (depth PNGs are skipped, never decoded). Rows (definitions in
:class:`TrajectoryStats`): counts, goal rate, obstacle penetration, closest simultaneous pair,
walking speed, path length, straightness, duration.

``--check`` exits 1 unless every synthetic column meets the synthetic-agents issue's bar:
>= 99 % of agents reach their goal, no frame with an agent's centre inside an obstacle, and no two
agents closer than 2 radius - 1 cm at any frame. ``--json PATH`` writes the numbers too.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tarfile
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Final

import numpy as np
import shapely
from omegaconf import DictConfig, OmegaConf
from scipy.spatial import cKDTree

from common.errors import FactoryError
from common.geometry import polyline_length_m
from common.paths import SCENES_DIR, resolve_data_root
from common.schemas import to_typed
from factory.dataset.manifest import read_manifest
from factory.dataset.reader import dataset_dir, shard_urls
from factory.dataset.samples import META_EXT, SampleMeta
from factory.render.humans import HumansConfig
from factory.scene.geometry import load_scene_geometry, walking_footprints
from factory.scene.obstacles import load_obstacle_map
from factory.sources.registry import load_scene_tracks
from factory.sources.tracks import resample

log = logging.getLogger(__name__)

MIN_GOAL_RATE: Final = 0.99  # synthetic-agents issue: >= 99 % of agents reach their goal
CONTACT_SLACK_M: Final = 0.01  # issue: no two agents closer than 2 radius - 1 cm
STRAIGHTNESS_MIN_PATH_M: Final = 1.0  # shorter walks (people standing) have no meaningful straightness
_FRAME_SEPARATION: Final = 1e5  # metres between frames in the (x, y, frame) KD-tree: never neighbours


@dataclass(frozen=True)
class TrajectorySet:
    """Trajectories of one source of one scene, flat.

    Attributes:
        label: column title.
        source: ``"real"`` or ``"synthetic"``.
        frames: (M,) int64 frame of every sample; xy_m: (M, 2) world metres; vel_mps: (M, 2) m/s.
        starts: (T + 1,) int64 offsets: trajectory ``i`` is rows ``starts[i]:starts[i + 1]``.
        outcomes: (T,) outcome of each trajectory (``replayed`` | ``goal`` | ``timeout``).
        blocked: everything that blocks walking (obstacles and box footprints), world metres.
        radius_m: body radius, metres.
        standing_speed_mps: slower frames count as standing.
        rate_hz: frame rate.
    """

    label: str
    source: str
    frames: np.ndarray
    xy_m: np.ndarray
    vel_mps: np.ndarray
    starts: np.ndarray
    outcomes: tuple[str, ...]
    blocked: shapely.Geometry
    radius_m: float
    standing_speed_mps: float
    rate_hz: float

    def pieces(self) -> Iterator[np.ndarray]:
        """(N, 2) positions of each trajectory."""
        for lo, hi in zip(self.starts[:-1], self.starts[1:]):
            yield self.xy_m[lo:hi]


@dataclass(frozen=True)
class TrajectoryStats:
    """Statistics of one :class:`TrajectorySet`; distances are centre to centre.

    Attributes:
        trajectories, frames: counts.
        goal_rate: share of trajectories with outcome ``goal`` (None for real tracks); timeouts.
        inside_obstacle_frames: frames whose centre lies in an obstacle or box footprint.
        body_overlap_frames: frames whose centre is closer than radius - 1 cm to one.
        min_obstacle_clearance_m: smallest centre-to-obstacle distance (0 when inside).
        min_pair_distance_m: smallest distance between two trajectories of the set at one frame;
            close_pair_frames: (pair, frame)s closer than 2 radius - 1 cm.
        min_distance_to_other_m: smallest distance to the dataset's other source at one frame
            (synthetic agents to replayed pedestrians in a mixed dataset), None without one.
        standing_share: share of frames slower than ``standing_speed_mps``.
        speed_*_mps: percentiles 10 / 50 / 90 of the speed of the other (walking) frames.
        walker_speed_*_mps: percentiles over trajectories (walks of at least
            ``STRAIGHTNESS_MIN_PATH_M``) of each one's median walking speed: comparable to the
            synthetic agents' preferred speeds, which frame weighting skews towards slow walkers.
        path_*_m: percentiles of the path length (sum of frame-to-frame steps).
        straightness_*: percentiles of straight start-end distance / path length, over walks of
            at least ``STRAIGHTNESS_MIN_PATH_M``.
        duration_median_s: median trajectory duration.
        radius_m: body radius the contact rows used.
    """

    trajectories: int
    frames: int
    goal_rate: float | None
    timeouts: int
    inside_obstacle_frames: int
    body_overlap_frames: int
    min_obstacle_clearance_m: float
    min_pair_distance_m: float | None
    close_pair_frames: int
    min_distance_to_other_m: float | None
    standing_share: float
    speed_p10_mps: float
    speed_median_mps: float
    speed_p90_mps: float
    walker_speed_p10_mps: float
    walker_speed_median_mps: float
    walker_speed_p90_mps: float
    path_p10_m: float
    path_median_m: float
    path_p90_m: float
    straightness_p10: float
    straightness_median: float
    straightness_p90: float
    duration_median_s: float
    radius_m: float


def min_pair_distance(frames: np.ndarray, xy_m: np.ndarray, below_m: float) -> tuple[float | None, int]:
    """Closest two samples of one frame, and the number of same-frame pairs closer than ``below_m``.

    Args:
        frames: (M,) int frame of each sample (one sample per trajectory and frame).
        xy_m: (M, 2) positions, metres.

    Returns:
        (smallest distance in metres or None if no frame has two samples, count).
    """
    if len(frames) < 2:
        return None, 0
    tree = cKDTree(np.column_stack([xy_m, frames * _FRAME_SEPARATION]))
    dist, _ = tree.query(tree.data, k=2)
    nearest = dist[:, 1]
    same_frame = nearest < _FRAME_SEPARATION / 2
    closest = float(nearest[same_frame].min()) if same_frame.any() else None
    return closest, len(tree.query_pairs(below_m)) if below_m > 0 else 0


def min_cross_distance(frames_a: np.ndarray, xy_a: np.ndarray, frames_b: np.ndarray, xy_b: np.ndarray) -> float | None:
    """Closest (a, b) pair of samples at one frame, metres (None if they never share a frame)."""
    if len(frames_a) == 0 or len(frames_b) == 0:
        return None
    tree = cKDTree(np.column_stack([xy_b, frames_b * _FRAME_SEPARATION]))
    dist, _ = tree.query(np.column_stack([xy_a, frames_a * _FRAME_SEPARATION]), k=1)
    same_frame = dist < _FRAME_SEPARATION / 2
    return float(dist[same_frame].min()) if same_frame.any() else None


def path_shape(pieces: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(T,) path lengths (metres) and (T,) straightness (NaN for paths shorter than the minimum)."""
    lengths = np.array([polyline_length_m(p) for p in pieces])
    straight = np.array([np.hypot(*(p[-1] - p[0])) for p in pieces])
    ok = lengths >= STRAIGHTNESS_MIN_PATH_M
    return lengths, np.where(ok, straight / np.where(ok, lengths, 1.0), np.nan)


def compute_stats(tset: TrajectorySet, other: TrajectorySet | None = None) -> TrajectoryStats:
    """Statistics of ``tset``; ``other`` is the same dataset's other source (for the cross distance)."""
    xy, r = tset.xy_m, tset.radius_m
    clearance = shapely.distance(tset.blocked, shapely.points(xy)) if len(xy) else np.zeros(0)
    inside = shapely.intersects_xy(tset.blocked, xy[:, 0], xy[:, 1]) if len(xy) else np.zeros(0, bool)
    closest, close = min_pair_distance(tset.frames, xy, 2 * r - CONTACT_SLACK_M)
    cross = min_cross_distance(tset.frames, xy, other.frames, other.xy_m) if other is not None else None
    speed = np.hypot(*tset.vel_mps.T)
    walking = speed[speed >= tset.standing_speed_mps]
    pieces = list(tset.pieces())
    lengths, straightness = path_shape(pieces)
    walker_speeds = _walker_speeds(tset, speed, lengths)
    synthetic = tset.source == "synthetic" and len(pieces) > 0
    return TrajectoryStats(
        trajectories=len(pieces),
        frames=len(xy),
        goal_rate=float(np.mean([o == "goal" for o in tset.outcomes])) if synthetic else None,
        timeouts=sum(o == "timeout" for o in tset.outcomes),
        inside_obstacle_frames=int(inside.sum()),
        body_overlap_frames=int((clearance < r - CONTACT_SLACK_M).sum()),
        min_obstacle_clearance_m=float(clearance.min()) if len(xy) else float("nan"),
        min_pair_distance_m=closest,
        close_pair_frames=close,
        min_distance_to_other_m=cross,
        standing_share=float(np.mean(speed < tset.standing_speed_mps)) if len(speed) else float("nan"),
        **_percentiles("speed", "_mps", walking),
        **_percentiles("walker_speed", "_mps", walker_speeds),
        **_percentiles("path", "_m", lengths),
        **_percentiles("straightness", "", straightness[np.isfinite(straightness)]),
        duration_median_s=float(np.median(np.diff(tset.starts) - 1)) / tset.rate_hz if len(pieces) else float("nan"),
        radius_m=r,
    )


def _walker_speeds(tset: TrajectorySet, speed: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """(W,) median walking speed of every walk of at least ``STRAIGHTNESS_MIN_PATH_M``, m/s."""
    out = []
    for (lo, hi), length in zip(zip(tset.starts[:-1], tset.starts[1:]), lengths):
        moving = speed[lo:hi][speed[lo:hi] >= tset.standing_speed_mps]
        if length >= STRAIGHTNESS_MIN_PATH_M and len(moving):
            out.append(np.median(moving))
    return np.asarray(out)


def _percentiles(name: str, unit: str, values: np.ndarray) -> dict[str, float]:
    p10, p50, p90 = np.percentile(values, [10, 50, 90]) if len(values) else (np.nan,) * 3
    return {f"{name}_p10{unit}": float(p10), f"{name}_median{unit}": float(p50), f"{name}_p90{unit}": float(p90)}


# -- loading --------------------------------------------------------------------------------------


def scene_blocked(scene_cfg: DictConfig, data_root: Path) -> shapely.Geometry:
    """Union of a scene's obstacle shapes and walking box footprints (prepared), world metres."""
    needs_tracks = not scene_cfg.obstacle_map and scene_cfg.get("bounds_m") is None
    tracks = load_scene_tracks(scene_cfg, data_root) if needs_tracks else None
    obstacles = load_obstacle_map(scene_cfg, data_root, tracks=tracks)
    boxes = load_scene_geometry(SCENES_DIR / scene_cfg.geometry) if scene_cfg.get("geometry") else ()
    union = shapely.union_all(list(obstacles.shapes()) + [shapely.Polygon(c) for c in walking_footprints(boxes)])
    shapely.prepare(union)
    return union


def iter_metas(shard: str | Path) -> Iterator[SampleMeta]:
    """The ``meta.json`` of every sample of a shard, in order (other members are skipped unread)."""
    with tarfile.open(shard, mode="r:") as tar:
        for member in tar:
            handle = tar.extractfile(member) if member.name.endswith("." + META_EXT) else None
            if handle is not None:
                yield SampleMeta.from_json(handle.read())


def trajectory_set(label: str, source: str, parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, str]],
                   blocked: shapely.Geometry, humans: HumansConfig, rate_hz: float) -> TrajectorySet:
    """Flatten (frames, xy, vel, outcome) parts into a set."""
    sizes = [len(f) for f, _, _, _ in parts]
    return TrajectorySet(
        label=label, source=source,
        frames=np.concatenate([f for f, _, _, _ in parts]).astype(np.int64),
        xy_m=np.concatenate([xy for _, xy, _, _ in parts]).reshape(-1, 2),
        vel_mps=np.concatenate([v for _, _, v, _ in parts]).reshape(-1, 2),
        starts=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        outcomes=tuple(o for _, _, _, o in parts), blocked=blocked,
        radius_m=float(humans.body_radius_m), standing_speed_mps=float(humans.standing_speed_mps),
        rate_hz=float(rate_hz),
    )


def load_dataset(path: str | Path, source: str | None = None, data_root: str | None = None) -> list[TrajectorySet]:
    """One set per source present in a factory dataset (``source`` keeps only that one), by ped id.

    The scene's obstacles are read from the raw data the dataset was made from (its manifest's
    config), under ``data_root`` if given (else :func:`common.paths.resolve_data_root`'s default).

    Raises:
        FactoryError: not a finished dataset, or its scene's inputs are missing.
    """
    root = dataset_dir(path)
    cfg = OmegaConf.create(read_manifest(root)["config"])
    humans = to_typed(HumansConfig, cfg.humans, "humans")
    blocked = scene_blocked(cfg.scene, resolve_data_root(data_root))
    sets = []
    for src in ("real", "synthetic"):
        if source not in (None, src):
            continue
        metas = sorted((m for url in shard_urls(root, source=src) for m in iter_metas(url)), key=lambda m: m.ped_id)
        parts = [
            (m.frame, np.column_stack([m.x_m, m.y_m]), np.column_stack([m.vx_mps, m.vy_mps]), m.outcome)
            for m in metas
        ]
        if parts:
            sets.append(trajectory_set(f"{root.name} [{src}]", src, parts, blocked, humans, cfg.rate_hz))
    return sets


def load_biwi(scene_name: str) -> TrajectorySet:
    """A real scene's tracks straight from the raw data, resampled to the factory grid.

    Raises:
        FactoryError: the scene's raw files are missing or malformed.
    """
    from common.paths import compose_config
    from factory.config import register_configs

    register_configs()
    cfg = compose_config("factory", [f"+scene={scene_name}"])
    data_root = resolve_data_root(cfg.data_root)
    tracks = load_scene_tracks(cfg.scene, data_root)
    grid = [g for g in (resample(t, cfg.rate_hz) for t in tracks.tracks) if g is not None]
    parts = [(g.frames, g.positions_m, g.velocities_mps, "replayed") for g in grid]
    return trajectory_set(f"biwi {scene_name} (raw)", "real", parts, scene_blocked(cfg.scene, data_root),
                          to_typed(HumansConfig, cfg.humans, "humans"), cfg.rate_hz)


# -- report ---------------------------------------------------------------------------------------

_ROWS: Final = (
    ("trajectories", "trajectories", "{:d}"),
    ("frames", "frames", "{:d}"),
    ("goal_rate", "reached goal", "{:.2%}"),
    ("timeouts", "timeouts", "{:d}"),
    ("inside_obstacle_frames", "frames centre in obstacle", "{:d}"),
    ("body_overlap_frames", "frames body in obstacle", "{:d}"),
    ("min_obstacle_clearance_m", "min obstacle clearance m", "{:.3f}"),
    ("min_pair_distance_m", "min pair distance m", "{:.3f}"),
    ("close_pair_frames", "pairs < 2r-1cm (pair-frames)", "{:d}"),
    ("min_distance_to_other_m", "min distance to other source m", "{:.3f}"),
    ("standing_share", "standing frames", "{:.1%}"),
    ("speed_p10_mps", "walking speed p10 m/s", "{:.2f}"),
    ("speed_median_mps", "walking speed median m/s", "{:.2f}"),
    ("speed_p90_mps", "walking speed p90 m/s", "{:.2f}"),
    ("walker_speed_p10_mps", "per-walker speed p10 m/s", "{:.2f}"),
    ("walker_speed_median_mps", "per-walker speed median m/s", "{:.2f}"),
    ("walker_speed_p90_mps", "per-walker speed p90 m/s", "{:.2f}"),
    ("path_p10_m", "path length p10 m", "{:.1f}"),
    ("path_median_m", "path length median m", "{:.1f}"),
    ("path_p90_m", "path length p90 m", "{:.1f}"),
    ("straightness_p10", "straightness p10", "{:.3f}"),
    ("straightness_median", "straightness median", "{:.3f}"),
    ("straightness_p90", "straightness p90", "{:.3f}"),
    ("duration_median_s", "duration median s", "{:.1f}"),
)


def format_table(columns: dict[str, TrajectoryStats]) -> str:
    """Rows = statistics, one column per set; ``-`` where a value does not apply."""
    head = ["statistic", *columns]
    rows = [head]
    for name, title, fmt in _ROWS:
        values = [getattr(stats, name) for stats in columns.values()]
        rows.append([title] + ["-" if v is None or v != v else fmt.format(v) for v in values])
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths)))
             for row in rows]
    return "\n".join(lines) + "\n"


def quality_failures(label: str, stats: TrajectoryStats) -> list[str]:
    """Where a synthetic column misses the issue's bar (empty when it meets it)."""
    out = []
    if stats.goal_rate is not None and stats.goal_rate < MIN_GOAL_RATE:
        out.append(f"{label}: {stats.goal_rate:.2%} reached the goal (< {MIN_GOAL_RATE:.0%})")
    if stats.inside_obstacle_frames:
        out.append(f"{label}: {stats.inside_obstacle_frames} frames with an agent inside an obstacle")
    limit = 2 * stats.radius_m - CONTACT_SLACK_M
    if stats.min_pair_distance_m is not None and stats.min_pair_distance_m < limit:
        out.append(f"{label}: two agents {stats.min_pair_distance_m:.3f} m apart (< {limit:.3f} m)")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status (0 ok, 1 ``--check`` failed, 2 usage or input error)."""
    parser = argparse.ArgumentParser(prog="python -m factory.stats", description=__doc__.split("\n\n")[0])
    parser.add_argument("datasets", nargs="*", help="factory dataset directories (or manifest.json)")
    parser.add_argument("--biwi", nargs="*", default=[], metavar="SCENE", help="add raw BIWI scenes (hotel, eth)")
    parser.add_argument("--source", choices=("real", "synthetic"), help="only this source of each dataset")
    parser.add_argument("--data-root", help="raw datasets root, if not the one a dataset recorded")
    parser.add_argument("--json", type=Path, help="also write the statistics here")
    parser.add_argument("--check", action="store_true", help="exit 1 unless synthetic columns meet the bar")
    args = parser.parse_args(argv)
    if not args.datasets and not args.biwi:
        parser.error("give at least one dataset directory or --biwi SCENE")
    columns: dict[str, TrajectoryStats] = {}
    try:
        for name in args.biwi:
            tset = load_biwi(name)
            columns[tset.label] = compute_stats(tset)
        for path in args.datasets:
            sets = load_dataset(path, args.source, args.data_root)
            for tset in sets:
                other = next((o for o in sets if o is not tset), None)
                columns[tset.label] = compute_stats(tset, other)
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    sys.stdout.write(format_table(columns))
    if args.json:
        args.json.write_text(json.dumps({k: asdict(v) for k, v in columns.items()}, indent=1) + "\n")
    failures = [f for label, st in columns.items() if st.goal_rate is not None for f in quality_failures(label, st)]
    if args.check:
        sys.stdout.write("".join(f"FAIL {f}\n" for f in failures) or "quality bar met\n")
    return 1 if args.check and failures else 0


def cli() -> int:
    """Console script ``socnav-stats`` (and ``python -m factory.stats``): :func:`main` on ``sys.argv``, warnings
    logged; Ctrl-C is one line, exit 130."""
    from common.cli import interruptible

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    return interruptible(main, hint="interrupted")


if __name__ == "__main__":
    sys.exit(cli())
