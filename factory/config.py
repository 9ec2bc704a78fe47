"""Typed schemas for the factory's Hydra config (a misspelt key fails at compose time).

Each config group (``scene``, ``camera``, ``humans``, ``writer``, ``synthetic``) has a dataclass,
registered in Hydra's ConfigStore as ``<group>/schema``; the YAML options under ``conf/`` select
it. The dataclasses hold the defaults, each in one place (``conf/README.md``): here, or beside
the code that owns the values (:class:`~factory.render.camera.CameraSpec`,
:class:`~factory.render.humans.HumansConfig`, :class:`crowd.orca.OrcaParams` for
``synthetic.orca``); the YAML holds only interpolations and what differs per option (a scene's
files). The schemas whose values cross into workers and simulators are frozen and reach them as
objects (:func:`common.schemas.to_typed`). :func:`validate_factory_config` checks values (ranges,
consistency) and raises :class:`~common.errors.ConfigError` naming the key.

How a run executes (``executor=local`` process pool or ``executor=ray``, :class:`RayConfig`) never
changes what it writes (both render the same units with the same code), so ``executor`` and ``ray``
are execution keys: left out of the manifest's recorded config and of the resume comparison, and a
dataset started with one executor resumes with the other, e.g. ``executor=ray ray.address=auto``
(join the running cluster) or ``executor=ray ray.num_cpus=2`` (a local Ray instance with 2 CPUs).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from common.errors import ConfigError
from common.paths import group_options
from common.schemas import schema_node
from common.storage import check_url, is_remote
from crowd.orca import OrcaParams
from factory.render.camera import CameraSpec, validate_camera
from factory.render.humans import HumansConfig
from factory.scene.checks import WalkwayLimits
from factory.sources.plausibility import PlausibilityRules

# ---- how a run executes its work units (never what it writes) ----

EXECUTORS: Final = ("local", "ray")
EXECUTOR_KEYS: Final = ("executor", "ray")  # execution keys (see module docstring)


@dataclass(frozen=True)
class RayConfig:
    """``executor=ray``: where the Ray cluster is and how units are spread over it.

    Attributes:
        address: ``null`` = start a local Ray instance in this process; ``auto`` = join the
            cluster this node belongs to (``ray start --head`` / ``--address``); or
            ``ray://HOST:10001`` (Ray Client) / ``HOST:6379``.
        num_cpus: CPUs of the local instance (``null`` = all of this machine); only with
            ``address: null`` (a cluster's CPUs are those its nodes registered).
        actors: render actors (each builds one PyBullet world, reused for all its units);
            ``null`` = the cluster's CPUs / ``cpus_per_actor``, at most one per unit.
        cpus_per_actor: Ray CPUs each actor reserves (TinyRenderer is single-threaded: 1).
        max_retries: further attempts of a unit that raised or whose actor died (0 = none).
        dashboard: start the Ray dashboard with a local instance (off: faster start).
        runtime_env: passed to ``ray.init`` (e.g. ``{working_dir: .}`` to ship the code to
            nodes that do not have it installed); empty = none.
    """

    address: Optional[str] = None
    num_cpus: Optional[int] = None
    actors: Optional[int] = None
    cpus_per_actor: float = 1.0
    max_retries: int = 2
    dashboard: bool = False
    runtime_env: dict[str, Any] = field(default_factory=dict)


def validate_executor_config(cfg: FactoryConfig) -> None:
    """Check ``executor`` and ``ray.*`` of a composed factory config; raises ConfigError naming the key."""
    if cfg.executor not in EXECUTORS:
        raise ConfigError("executor", f"must be one of {'|'.join(EXECUTORS)}, got {cfg.executor!r}")
    if cfg.executor == "ray":
        validate_ray_config(cfg.ray)


def validate_ray_config(ray_cfg: RayConfig) -> None:
    """Check ``ray.*`` values; raises ConfigError naming the first bad key."""
    if ray_cfg.num_cpus is not None:
        if ray_cfg.address is not None:
            raise ConfigError(
                "ray.num_cpus",
                f"only applies to a local instance (ray.address=null); the cluster at {ray_cfg.address!r} "
                "has the CPUs its nodes registered",
            )
        if ray_cfg.num_cpus < 1:
            raise ConfigError("ray.num_cpus", f"must be >= 1 (or null for all), got {ray_cfg.num_cpus}")
    if ray_cfg.actors is not None and ray_cfg.actors < 1:
        raise ConfigError("ray.actors", f"must be >= 1 (or null for one per CPU), got {ray_cfg.actors}")
    if ray_cfg.cpus_per_actor <= 0:
        raise ConfigError("ray.cpus_per_actor", f"must be > 0, got {ray_cfg.cpus_per_actor}")
    if ray_cfg.max_retries < 0:
        raise ConfigError("ray.max_retries", f"must be >= 0, got {ray_cfg.max_retries}")


@dataclass
class SourceConfig:
    """Where a scene's tracks come from (paths relative to ``data_root``)."""

    type: str = MISSING  # registered adapter: biwi_obsmat | ucy_vsp | plain_txt
    path: str = MISSING
    annotation_hz: float = 2.5  # annotation rate of BIWI obsmat (rows every 0.4 s)
    video_fps: Optional[float] = None  # frame-number rate; None = derive from the data
    groups: Optional[str] = None  # groups.txt (BIWI), relative to data_root
    image_size_px: Optional[list[int]] = None  # [width, height] for centre-origin pixels (UCY)
    # Metric `frame id x y` tracks shipped beside the pixel annotation, checked at scene build
    # (factory/sources/world_tracks.py): same = our world frame, other = another calibration.
    world_tracks: Optional[str] = None
    world_tracks_frame: str = "same"
    world_tracks_tolerance_m: float = 0.1


@dataclass
class SceneConfig:
    """One recorded scene: tracks, homography, obstacle map and hand-authored geometry."""

    name: str = MISSING
    source: SourceConfig = field(default_factory=SourceConfig)
    homography: Optional[str] = None  # H.txt, pixels -> metres (relative to data_root)
    pixel_order: str = "col_row"  # col_row: H @ [col, row, 1]; row_col: H @ [row, col, 1]
    # What H.txt takes: image pixels (top-left origin, row down), or centred_y_up: the .vsp's own
    # centre-origin y-up coordinates (factory/sources/homography.py, scenes/README.md).
    homography_input: str = "image"
    accept_mirrored: bool = False  # keep a scene whose pixel -> world map mirrors the place (refused otherwise)
    obstacle_map: Optional[str] = None  # map.png, non-zero = obstacle (relative to data_root)
    reference_image: Optional[str] = None  # a video frame, background for plots
    geometry: Optional[str] = None  # hand-authored static geometry YAML (relative to scenes/)
    bounds_m: Optional[list[float]] = None  # [xmin, xmax, ymin, ymax]; None = from the map
    obstacle_height_m: float = 2.0
    simplify_tolerance_m: float = 0.03  # polygon simplification of the obstacle map
    min_obstacle_area_m2: float = 0.005  # blobs smaller than this are dropped (and counted)
    obstacle_line_width_m: float = 0.2  # walls made of a .vsp obstacle section's polylines
    plausibility: PlausibilityRules = field(default_factory=PlausibilityRules)  # tracks that cannot be real
    walkway: WalkwayLimits = field(default_factory=WalkwayLimits)  # track points in authored boxes / off bounds


@dataclass(frozen=True)
class WriterConfig:
    """WebDataset shard writer."""

    maxcount: int = 2000  # samples (pedestrian trajectories) per shard at most
    maxsize: int = 512 * 1024 * 1024  # bytes per shard at most (a single larger sample is kept whole)
    png_compression: int = 3  # zlib level 0-9 for the 16-bit depth PNG (lossless at any level)


@dataclass(frozen=True)
class SyntheticConfig:
    """Random-goal virtual agents (global path + ORCA local avoidance), see factory.synthetic.

    ``orca`` is :class:`crowd.orca.OrcaParams` (its defaults); ``conf/synthetic/default.yaml`` ties
    its ``radius_m`` to ``humans.body_radius_m`` and its ``max_speed_mps`` to ``speed_max_mps``.
    """

    trajectories: int = 600  # agents spawned in total (with agents=mixed: at most, within the replay)
    target_agents: int = 12  # agents kept in the scene at once
    min_start_goal_m: float = 5.0  # straight start-goal distance at least
    goal_radius_m: float = 0.3  # arrived within this distance of the goal
    timeout_s: float = 60.0  # an agent still walking after this long ends with outcome "timeout"
    # Preferred speeds: normal truncated to [min, max]. BIWI walkers' per-trajectory median speeds
    # have mean 1.48 / 1.54 m/s and std 0.34 / 0.28 m/s (hotel / eth, 276 / 330 walks of >= 2 m).
    speed_mean_mps: float = 1.5
    speed_std_mps: float = 0.3
    speed_min_mps: float = 0.6
    speed_max_mps: float = 2.2
    planner_clearance_margin_m: float = 0.1  # paths keep orca.radius_m + this from obstacles
    planner_resolution_m: float = 0.2  # planner grid cell, metres (0.1: 4x slower Dijkstra on ETH)
    waypoint_reach_m: float = 0.5  # head for the next waypoint within this distance
    spawn_separation_m: float = 1.0  # a new start is at least this far from anyone present
    spawn_tries: int = 20  # start/goal draws per free slot and frame
    lanes: int = 16  # at most this many crowds side by side, laid end to end in time (speed only; 1 with replay)
    replan_after_s: float = 2.0  # an agent that moved less than replan_progress_m in this long replans
    replan_progress_m: float = 0.5
    contact_tolerance_m: float = 0.005  # a step ending closer than 2 radius - this (and closer) is held
    # Pushes (DART-style noise in the simulation, so the data shows walkers recovering): each agent is pushed
    # on average once every push_every_s (0 = never): for push_duration_s its preferred velocity is turned by
    # U(1/2, 1) x push_angle_deg, left or right, and ORCA, the obstacles and the contact guard act as always.
    push_every_s: float = 0.0
    push_duration_s: float = 0.5
    push_angle_deg: float = 60.0
    orca: OrcaParams = field(default_factory=OrcaParams)


@dataclass
class SelectConfig:
    """Which pedestrians are recorded (all others still walk in the world and are seen).

    Real and synthetic ids overlap (both count from 0), so with ``agents=mixed`` a selection applies
    to each source it names: ``source`` (``real`` | ``synthetic``) records that source only, ``null``
    both, each with its own ``max_pedestrians`` and ``ped_ids`` (the run logs what it picked).
    """

    max_pedestrians: Optional[int] = None  # the first N usable pedestrians by id, of each selected source
    ped_ids: Optional[list[int]] = None  # these ids, of each selected source
    source: Optional[str] = None  # real | synthetic: only that source's trajectories; null = every recorded one


@dataclass
class PreviewConfig:
    """``python -m factory.preview``: whose eyes the depth strip shows."""

    ped_id: Optional[int] = None  # None = the pedestrian who walks farthest
    every: int = 10  # frames between strip images
    count: int = 6  # images in the strip


@dataclass
class FactoryConfig:
    """Top-level ``python -m factory.run`` config."""

    scene: Optional[SceneConfig] = None  # chosen with +scene=NAME
    camera: CameraSpec = field(default_factory=CameraSpec)
    humans: HumansConfig = field(default_factory=HumansConfig)
    writer: WriterConfig = field(default_factory=WriterConfig)
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    select: SelectConfig = field(default_factory=SelectConfig)
    preview: PreviewConfig = field(default_factory=PreviewConfig)
    agents: str = "real"  # real | synthetic | mixed
    data_root: Optional[str] = None  # None = ../shared/data next to the repo (YAML default: $SOCNAV_DATA_ROOT)
    out_dir: Optional[str] = None  # None = outputs/datasets/<scene>[-<agents>]; or an fsspec URL (s3://...)
    staging_dir: Optional[str] = None  # remote out_dir only: local render dir; None = outputs/staging/<url hash>
    workers: int = 1
    executor: str = "local"  # local (process pool) | ray (RayConfig above, docs/scaling.md)
    ray: RayConfig = field(default_factory=RayConfig)
    unit_size: int = 8  # recorded pedestrians per work unit
    rate_hz: float = 10.0
    seed: int = 0
    test_fraction: float = 0.1
    overwrite: bool = False
    progress: bool = True


# Keys that change how a run executes but never what it writes (excluded from the manifest's
# recorded config and from the resume comparison).
EXECUTION_KEYS: Final = (
    "workers", "out_dir", "staging_dir", "overwrite", "progress", "preview", "data_root", *EXECUTOR_KEYS
)


def register_configs() -> None:
    """Register every schema in Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    store.store(name="factory_schema", node=schema_node(FactoryConfig))
    for group, schema in (
        ("scene", SceneConfig),
        ("camera", CameraSpec),
        ("humans", HumansConfig),
        ("writer", WriterConfig),
        ("synthetic", SyntheticConfig),
    ):
        store.store(group=group, name="schema", node=schema_node(schema))


def _check(ok: bool, key: str, problem: str) -> None:
    if not ok:
        raise ConfigError(key, problem)


def validate_factory_config(cfg: FactoryConfig) -> None:
    """Check a composed factory config; raises ConfigError naming the first bad key."""
    _check(
        cfg.scene is not None,
        "scene",
        "no scene selected: add +scene=NAME (e.g. +scene=hotel; options: "
        + ", ".join(group_options("scene"))
        + ")",
    )
    validate_camera(cfg.camera)
    _check(cfg.workers >= 1, "workers", f"must be >= 1, got {cfg.workers}")
    _check(cfg.unit_size >= 1, "unit_size", f"must be >= 1, got {cfg.unit_size}")
    _check(cfg.rate_hz > 0, "rate_hz", f"must be > 0, got {cfg.rate_hz}")
    _check(0 <= cfg.test_fraction < 1, "test_fraction", f"must be in [0, 1), got {cfg.test_fraction}")
    _check(cfg.agents in ("real", "synthetic", "mixed"), "agents", f"must be real|synthetic|mixed, got {cfg.agents!r}")
    _check(cfg.writer.maxcount >= 1, "writer.maxcount", f"must be >= 1, got {cfg.writer.maxcount}")
    _check(cfg.writer.maxsize >= 1, "writer.maxsize", f"must be >= 1, got {cfg.writer.maxsize}")
    _check(0 <= cfg.writer.png_compression <= 9, "writer.png_compression", "must be in 0..9")
    _check(cfg.humans.height_m > cfg.camera.eye_height_m * 0.5, "humans.height_m", "implausibly small")
    validate_executor_config(cfg)
    if is_remote(cfg.out_dir):
        check_url(cfg.out_dir, "out_dir")
    _check(not is_remote(cfg.staging_dir), "staging_dir", "must be a local directory (it is where a remote "
           "out_dir is rendered before it is published)")
