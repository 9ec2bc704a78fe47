"""Typed schema of ``conf/evaluate.yaml`` (a misspelt key fails at compose time) and its checks.

Where the defaults live (one place each, ``conf/README.md``): the evaluator's own values
(``datasets``, ``episodes``, ``metrics``, ``planner``, ``report``, the policies' settings) in the
YAML files — ``conf/evaluate.yaml`` and ``conf/policies/<name>.yaml`` — so every field here is
``MISSING``; the shared behaviour models' parameters in their ``crowd`` dataclasses
(``OrcaParams``, ``SocialForceParams``: the policy YAMLs only wire other settings into them); the
camera and bodies in the factory's groups (``conf/camera``, ``conf/humans``, with the factory's
schemas), which must be the evaluated datasets' (checked in :mod:`evaluate.datasets`). The split
and the crowd come from each dataset's ``manifest.json``, never from this config.

:func:`validate_evaluate_config` checks values and raises :class:`~common.errors.ConfigError`
naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

from common.errors import ConfigError
from common.schemas import schema_node
from evaluate.policies.base import PlannerConfig
from evaluate.policies.registry import PolicyConfig, policy_schemas
from evaluate.statistics import BootstrapSpec
from factory.config import CameraSpec, HumansConfig, validate_camera
from factory.config import register_configs as register_factory_configs


@dataclass
class DatasetsConfig:
    """The factory datasets evaluated (one per scene): their manifests give the split and the crowd.

    Attributes:
        root: where the datasets are (the factory's default ``outputs/datasets``, relative to the
            launch directory), or an absolute path or fsspec URL.
        names: dataset directories relative to ``root`` (the factory's default names
            ``<scene>-real``), or absolute paths / URLs.
    """

    root: str = MISSING
    names: list[str] = MISSING


@dataclass
class EpisodesConfig:
    """Which pedestrians become episodes, and the rules of an episode (paper: online evaluation)."""

    split: str = MISSING  # the factory split evaluated (train | test), as each dataset's manifest drew it
    rate_hz: float = MISSING  # control rate; must be the datasets' frame rate
    max_episodes: int | None = MISSING  # per scene, the first N by ped id (quick runs, tests)
    ped_ids: list[int] | None = MISSING  # only these pedestrians
    min_start_goal_m: float = MISSING  # skip pedestrians that start this close to their goal
    success_radius_m: float = MISSING
    end_on_success: bool = MISSING
    arrival_radius_m: float = MISSING
    time_limit_factor: float = MISSING  # time limit = factor x GT duration + extra
    time_limit_extra_s: float = MISSING
    max_speed_mps: float = MISSING  # every policy's velocity is capped (GT replay excepted)
    preferred_speed_mps: float | None = MISSING  # None = the replaced pedestrian's mean GT speed


@dataclass
class MetricsConfig:
    """Social score circles (centre-to-centre radii, increasing) and the cost of being inside each."""

    social_radii_m: list[float] = MISSING
    social_costs: list[float] = MISSING


@dataclass
class BootstrapConfig:
    """The intervals of every report table (:class:`evaluate.statistics.BootstrapSpec`)."""

    resamples: int = MISSING  # resamples of the episodes
    seed: int = MISSING
    confidence: float = MISSING  # coverage of an interval, in (0, 1)


@dataclass
class ReportConfig:
    """What goes into the report directory besides the tables, and the tables' statistics."""

    bootstrap: BootstrapConfig = field(default_factory=BootstrapConfig)
    reference: str | None = MISSING  # the row every other is compared with (paired); None = cv when evaluated
    plots: bool = MISSING
    videos: int = MISSING  # episodes per scene and policy with a GIF (top view + depth view)
    video_every: int = MISSING  # control steps per GIF frame
    video_width_px: int = MISSING  # width of the top-view half of a GIF frame


@dataclass
class DriverNoiseConfig:
    """``rollouts.driver_noise`` (:mod:`evaluate.driver_noise`): DART noise on the driving policy's velocity."""

    std_mps: float = MISSING  # stationary std of each component, m/s; 0 = no noise
    correlation_s: float = MISSING  # correlation time of the AR(1) noise, s; 0 = white
    seed: int = MISSING  # with each episode's key, seeds its noise


@dataclass
class RolloutsConfig:
    """``python -m evaluate.rollouts`` only (:mod:`evaluate.rollouts`): where each dataset's recorded episodes go."""

    out_root: str | None = MISSING  # <out_root>/<dataset>-<name>; None = datasets.root
    name: str | None = MISSING  # None = <policy>[-<label_policy>]-<split>
    label_policy: str | None = MISSING  # a policy of ``policies`` whose velocity at each step is the target
    unit_episodes: int = MISSING  # episodes per committed block (the grain of resume)
    id_offset: int = MISSING  # added to each sample's ped_id (the replaced pedestrian's): keys unique across datasets
    png_compression: int = MISSING  # zlib level 0-9 of the depth PNGs (lossless at any level)
    overwrite: bool = MISSING  # replace an output dataset made with another config
    driver_noise: DriverNoiseConfig = field(default_factory=DriverNoiseConfig)


@dataclass
class EvaluateConfig:
    """Top-level ``python -m evaluate.run`` config."""

    datasets: DatasetsConfig = field(default_factory=DatasetsConfig)
    camera: CameraSpec = field(default_factory=CameraSpec)
    humans: HumansConfig = field(default_factory=HumansConfig)
    episodes: EpisodesConfig = field(default_factory=EpisodesConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    rollouts: RolloutsConfig = field(default_factory=RolloutsConfig)
    policies: dict[str, PolicyConfig] = field(default_factory=dict)  # the ``policies`` group's selected options
    # A path or a list of paths (ablation table); OmegaConf 2.3 has no Union[str, list[str]].
    checkpoint: Any = MISSING
    data_root: str | None = MISSING  # the raw data the datasets were made from; None = ../shared/data
    out_dir: str | None = MISSING  # None = <hydra run dir>/report
    workers: int = MISSING
    progress: bool = MISSING


def register_configs() -> None:
    """Register the evaluate schema, every policy schema and the factory group schemas (idempotent)."""
    register_factory_configs()
    store = ConfigStore.instance()
    store.store(name="evaluate_schema", node=schema_node(EvaluateConfig))  # frozen camera, humans
    for name, schema in policy_schemas().items():
        store.store(group="policy_schema", name=name, node=schema)


def _check(ok: bool, key: str, problem: str) -> None:
    if not ok:
        raise ConfigError(key, problem)


def checkpoints(cfg: DictConfig) -> list[str]:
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
    from train.run_dir import CHECKPOINT_DIR

    own = root / CHECKPOINT_DIR / POLICY_NAME
    found = [own] if own.is_file() else sorted(root.glob(f"*/{CHECKPOINT_DIR}/{POLICY_NAME}"))
    if not found:
        raise ConfigError("checkpoint", f"{path} is a directory without {CHECKPOINT_DIR}/{POLICY_NAME} or "
                                        f"*/{CHECKPOINT_DIR}/{POLICY_NAME} (a training run or multirun dir)")
    return [str(p) for p in found]


def validate_evaluate_config(cfg: DictConfig) -> None:
    """Check a composed evaluate config; raises ConfigError naming the first bad key."""
    _check(len(cfg.datasets.names) > 0, "datasets.names", "no dataset to evaluate")
    ep = cfg.episodes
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
    _check(cfg.planner.clearance_margin_m >= 0, "planner.clearance_margin_m", "must be >= 0")
    _check(cfg.planner.resolution_m > 0, "planner.resolution_m", "must be > 0")
    validate_camera(cfg.camera)
    _check(cfg.workers >= 1, "workers", f"must be >= 1, got {cfg.workers}")
    _check(len(cfg.policies) > 0, "policies", "no policy to evaluate")
    for name, policy in cfg.policies.items():
        if policy.per_checkpoint:
            _check(bool(checkpoints(cfg)), "checkpoint", f"{name} needs checkpoint=PATH (or a list of paths)")
    _check(cfg.report.videos >= 0, "report.videos", "must be >= 0")
    _check(cfg.report.video_every >= 1, "report.video_every", "must be >= 1")
    boot = cfg.report.bootstrap
    _check(boot.resamples >= 1, "report.bootstrap.resamples", f"must be >= 1, got {boot.resamples}")
    _check(0.0 < boot.confidence < 1.0, "report.bootstrap.confidence", f"must be in (0, 1), got {boot.confidence}")


def bootstrap_spec(cfg: DictConfig) -> BootstrapSpec:
    """``report.bootstrap`` as the statistics module's settings."""
    boot = cfg.report.bootstrap
    return BootstrapSpec(int(boot.resamples), int(boot.seed), float(boot.confidence))
