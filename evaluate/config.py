"""Typed schema of ``conf/evaluate.yaml`` (a misspelt key fails at compose time) and its checks.

The scenes, camera and humans nodes reuse the factory's groups and schemas (``conf/scene``,
``conf/camera``, ``conf/humans``): ``evaluate.yaml`` puts the BIWI scenes under ``scenes.<name>``
through its defaults list (``scene@scenes.hotel: hotel``), so one run evaluates several scenes.
:func:`validate_evaluate_config` checks values and raises :class:`~common.errors.ConfigError`
naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Optional

from hydra.core.config_store import ConfigStore

from common.errors import ConfigError
from common.schemas import schema_node
from factory.config import CameraSpec, HumansConfig, SceneConfig, validate_camera
from factory.config import register_configs as register_factory_configs

POLICY_NAMES: Final = ("deepsocnav", "orca", "sfm", "gt", "cv")


@dataclass
class EpisodesConfig:
    """Which pedestrians become episodes, and the rules of an episode (paper: online evaluation)."""

    scenes: list[str] = field(default_factory=lambda: ["hotel", "eth"])  # keys of ``scenes``
    split: str = "test"  # the factory's split (a seeded hash of scene, source, id)
    seed: int = 0  # must equal the factory run's ``seed`` (defines the split)
    test_fraction: float = 0.1  # must equal the factory run's ``test_fraction``
    rate_hz: float = 10.0  # control rate (paper: 10 Hz); also the replay grid
    max_episodes: Optional[int] = None  # per scene, the first N by ped id (quick runs, tests)
    ped_ids: Optional[list[int]] = None  # only these pedestrians
    min_start_goal_m: float = 1.5  # skip pedestrians that start this close to their goal
    success_radius_m: float = 1.5  # paper: the goal is a circle of 1.5 m radius
    end_on_success: bool = False  # True: the episode ends on entering the goal circle
    arrival_radius_m: float = 0.1  # else it ends this close, or on moving away inside the circle
    time_limit_factor: float = 2.0  # time limit = factor x GT duration + extra
    time_limit_extra_s: float = 5.0
    max_speed_mps: float = 2.0  # every policy's velocity is capped (GT replay excepted)
    preferred_speed_mps: Optional[float] = None  # None = the replaced pedestrian's mean GT speed


@dataclass
class MetricsConfig:
    """Social score circles (paper: r = 0.5, 0.75, 1.0 m cost 1, 0.5, 0.1), centre-to-centre."""

    social_radii_m: list[float] = field(default_factory=lambda: [0.5, 0.75, 1.0])
    social_costs: list[float] = field(default_factory=lambda: [1.0, 0.5, 0.1])


@dataclass
class PlannerConfig:
    """Global path for ORCA and SFM (crowd.GridPlanner); they head for the next waypoint."""

    enabled: bool = True
    clearance_m: float = 0.3  # body radius 0.2 m + 0.1 m
    resolution_m: float = 0.1
    waypoint_reach_m: float = 0.5


@dataclass
class OrcaPolicyConfig:
    """ORCA with full knowledge of the others (crowd.OrcaParams; radius = humans.body_radius_m)."""

    neighbor_dist_m: float = 10.0
    max_neighbors: int = 10
    time_horizon_s: float = 3.0
    time_horizon_obst_s: float = 2.0
    # ORCA keeps exactly the radius it is given; replayed neighbours that change velocity then graze
    # the agent at 0.38-0.40 m centre distance (contacts, by the metric's 2 x 0.2 m), so it plans
    # with this extra margin (chosen: 5 cm; RVO2 and CrowdNav agents also plan with a margin).
    radius_margin_m: float = 0.05
    seed: int = 0


@dataclass
class SfmPolicyConfig:
    """Social Force Model (crowd.social_force: values and sources in its docstring)."""

    relaxation_per_s: float = 2.3
    agent_strength_mps2: float = 2.66
    agent_range_m: float = 0.79
    agent_distance_m: float = 0.4
    agent_anisotropy: float = 0.59
    obstacle_strength_mps2: float = 50.0
    obstacle_range_m: float = 0.2
    obstacle_distance_m: float = 0.0
    obstacle_anisotropy: float = 1.0
    fov_deg: float = 135.0
    view_range_m: float = 7.0
    anticipation_s: float = 2.0


@dataclass
class DeepSocNavConfig:
    """The learned policy (loaded through train/)."""

    device: str = "cpu"
    threads: int = 1  # torch threads per worker process


@dataclass
class ReportConfig:
    """What goes into the report directory besides the tables."""

    plots: bool = True
    videos: int = 2  # episodes per scene and policy with a GIF (top view + depth view)
    video_every: int = 2  # control steps per GIF frame
    video_width_px: int = 480  # width of the top-view half of a GIF frame


@dataclass
class EvaluateConfig:
    """Top-level ``python -m evaluate.run`` config."""

    scenes: dict[str, SceneConfig] = field(default_factory=dict)
    camera: CameraSpec = field(default_factory=CameraSpec)
    humans: HumansConfig = field(default_factory=HumansConfig)
    episodes: EpisodesConfig = field(default_factory=EpisodesConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    orca: OrcaPolicyConfig = field(default_factory=OrcaPolicyConfig)
    sfm: SfmPolicyConfig = field(default_factory=SfmPolicyConfig)
    deepsocnav: DeepSocNavConfig = field(default_factory=DeepSocNavConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    policies: list[str] = field(default_factory=lambda: ["orca", "sfm", "gt", "cv"])
    checkpoint: Any = None  # a path, or a list of paths (ablation table); needed by deepsocnav
    data_root: Optional[str] = None  # None = ../shared/data next to the repo (YAML default: $SOCNAV_DATA_ROOT)
    out_dir: Optional[str] = None  # None = <hydra run dir>/report
    workers: int = 1
    progress: bool = True


def register_configs() -> None:
    """Register the evaluate schema and the factory group schemas (idempotent)."""
    register_factory_configs()
    ConfigStore.instance().store(name="evaluate_schema", node=schema_node(EvaluateConfig))  # frozen camera, humans


def _check(ok: bool, key: str, problem: str) -> None:
    if not ok:
        raise ConfigError(key, problem)


def checkpoints(cfg: Any) -> list[str]:
    """``checkpoint`` as a list of checkpoint files (empty when unset).

    A directory stands for the policy checkpoints under it: a training run dir's
    ``checkpoints/policy.pt``, or every ``*/checkpoints/policy.pt`` of a multirun sweep dir (sorted by
    job dir), so ``checkpoint=multirun/train/<time>`` evaluates a whole ablation sweep (its job dirs'
    names, e.g. ``experiment=noAux``, would otherwise need quoting inside a Hydra list).

    Raises:
        ConfigError: a directory holds no policy checkpoint.
    """
    value = cfg.checkpoint
    if value is None:
        return []
    paths = [value] if isinstance(value, str) else [str(v) for v in value]
    return [found for path in paths for found in _expand_checkpoint_dir(path)]


def _expand_checkpoint_dir(path: str) -> list[str]:
    root = Path(path).expanduser()
    if not root.is_dir():
        return [path]
    from train.checkpoint import POLICY_NAME  # torch: only when a directory is given
    from train.setup import CHECKPOINT_DIR

    own = root / CHECKPOINT_DIR / POLICY_NAME
    found = [own] if own.is_file() else sorted(root.glob(f"*/{CHECKPOINT_DIR}/{POLICY_NAME}"))
    if not found:
        raise ConfigError("checkpoint", f"{path} is a directory without {CHECKPOINT_DIR}/{POLICY_NAME} or "
                                        f"*/{CHECKPOINT_DIR}/{POLICY_NAME} (a training run or multirun dir)")
    return [str(p) for p in found]


def validate_evaluate_config(cfg: Any) -> None:
    """Check a composed evaluate config; raises ConfigError naming the first bad key."""
    ep = cfg.episodes
    _check(len(ep.scenes) > 0, "episodes.scenes", "no scene to evaluate")
    for name in ep.scenes:
        _check(
            name in cfg.scenes,
            "episodes.scenes",
            f"scene {name!r} is not configured (have: {', '.join(cfg.scenes) or 'none'}); "
            f"add it with +scene@scenes.{name}={name}",
        )
    _check(ep.split in ("train", "test"), "episodes.split", f"must be train|test, got {ep.split!r}")
    _check(ep.rate_hz > 0, "episodes.rate_hz", f"must be > 0, got {ep.rate_hz}")
    _check(ep.success_radius_m > 0, "episodes.success_radius_m", "must be > 0")
    _check(ep.arrival_radius_m >= 0, "episodes.arrival_radius_m", "must be >= 0")
    _check(ep.time_limit_factor > 0, "episodes.time_limit_factor", "must be > 0")
    _check(ep.max_speed_mps > 0, "episodes.max_speed_mps", "must be > 0")
    _check(ep.max_episodes is None or ep.max_episodes >= 1, "episodes.max_episodes", "must be >= 1")
    pref = ep.preferred_speed_mps
    _check(pref is None or pref > 0, "episodes.preferred_speed_mps", "must be > 0 or null")
    radii, costs = list(cfg.metrics.social_radii_m), list(cfg.metrics.social_costs)
    _check(len(radii) == len(costs) > 0, "metrics.social_costs", "needs one cost per radius")
    _check(radii == sorted(radii) and radii[0] > 0, "metrics.social_radii_m", "must be increasing and > 0")
    validate_camera(cfg.camera)
    _check(cfg.workers >= 1, "workers", f"must be >= 1, got {cfg.workers}")
    _check(len(cfg.policies) > 0, "policies", "no policy to evaluate")
    for name in cfg.policies:
        _check(name in POLICY_NAMES, "policies", f"unknown policy {name!r}; known: {', '.join(POLICY_NAMES)}")
    _check(len(set(cfg.policies)) == len(cfg.policies), "policies", "a policy is listed twice")
    if "deepsocnav" in cfg.policies:
        _check(bool(checkpoints(cfg)), "checkpoint", "deepsocnav needs checkpoint=PATH (or a list of paths)")
    _check(cfg.report.videos >= 0, "report.videos", "must be >= 0")
    _check(cfg.report.video_every >= 1, "report.video_every", "must be >= 1")
