"""``run_evaluation(cfg, out_dir)``: datasets -> episodes -> (policy, episode) tasks -> report directory.

Order of work, so bad input fails before anything runs: validate the config, build every policy's
factory from its config (``policies.<name>``), open the datasets (their manifests, the raw inputs
they were made from, the factory's population and split: :mod:`evaluate.datasets`), check every
checkpoint loads, fits the camera and never trained on the evaluated pedestrians; build the
episodes; then run the tasks (workers), and write the report: ``report.md``, ``report.html``,
``episodes.csv``, ``config.yaml``, ``plots/``, ``videos/``.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from common.paths import resolve_data_root
from evaluate.comparison import (
    HEADLINE_METRICS,
    bootstrap_note,
    choose_reference,
    episode_values,
    means_table,
    paired_tables,
    policy_intervals,
)
from evaluate.config import bootstrap_spec, checkpoints, validate_evaluate_config
from evaluate.datasets import EvalDataset, check_unseen, open_datasets
from evaluate.episodes import build_episodes, episode_rules
from evaluate.episodes_csv import METRIC_KEYS, write_episodes_csv
from evaluate.paper import checkpoint_name
from evaluate.plots import SceneView, metrics_figure, trajectories_figure
from evaluate.policies.deepsocnav import check_camera
from evaluate.policies.registry import policy_factory
from evaluate.replay import CrowdReplay
from evaluate.report import (
    Intervals,
    build_tables,
    definitions,
    per_scene_table,
    summarise,
    throughput_table,
)
from evaluate.statistics import BootstrapSpec
from evaluate.tables import to_html, to_markdown, to_text
from evaluate.types import EpisodeRecord, EpisodeSpec, PolicyEntry
from evaluate.video import write_episode_gif
from evaluate.workers import EvalSpec, SceneSpec, Task, run_tasks
from factory.render.camera import CameraSpec
from factory.scene.geometry import walking_footprints
from factory.sources.parsing import scene_homography
from factory.sources.population import max_concurrent

log = logging.getLogger(__name__)


@dataclass
class EvaluationResult:
    """What a run did (returned to callers and tests)."""

    out_dir: Path
    episodes: list[EpisodeSpec]
    records: list[EpisodeRecord]
    summary: dict[str, dict[str, float]]
    intervals: Intervals  # label -> metric -> mean with its bootstrap interval
    bootstrap: BootstrapSpec
    skipped: dict[str, int] = field(default_factory=dict)
    datasets: dict[str, str] = field(default_factory=dict)  # scene -> the dataset evaluated
    wall_s: float = 0.0
    files: list[Path] = field(default_factory=list)

    def headline(self) -> str:
        """The main metrics of every policy with their intervals, as a plain-text table (printed at the end)."""
        note = bootstrap_note(self.bootstrap, len(self.episodes), paired=False)
        n = len(self.episodes)
        return to_text(means_table(f"{n} episode{'s' * (n != 1)}, mean [interval]", self.intervals, HEADLINE_METRICS,
                                   note))


def policy_entries(cfg: DictConfig) -> list[PolicyEntry]:
    """One entry per report row, sorted by the policies' ``order``; a ``per_checkpoint`` policy once
    per checkpoint.

    With several checkpoints each is labelled ``<name>[<variant>]`` (the paper's ablation name
    found in its path, else its parent directory's name).
    """
    entries = []
    for name in sorted(cfg.policies, key=lambda n: (cfg.policies[n].order, n)):
        node = cfg.policies[name]
        make = policy_factory(name, node)
        if not node.per_checkpoint:
            entries.append(PolicyEntry(name, name, node.order, node.paper, None, make))
            continue
        paths = checkpoints(cfg)
        for path in paths:
            label = name if len(paths) == 1 else f"{name}[{checkpoint_name(path)}]"
            while label in {e.label for e in entries}:
                label += "'"
            entries.append(PolicyEntry(label, name, node.order, node.paper, str(Path(path).expanduser().resolve()),
                                       make))
    return entries


def prepare_scenes(
    cfg: DictConfig, datasets: Sequence[EvalDataset], data_root: Path
) -> tuple[dict[str, SceneSpec], dict[str, SceneView], list[EpisodeSpec], dict[str, int]]:
    """The evaluated datasets as worker scenes, plot views and episodes; returns (scene specs, scene
    views, episodes, skipped counts)."""
    specs, views, episodes, skipped = {}, {}, [], {}
    for dataset in datasets:
        name, scene, population = dataset.name, dataset.scene, dataset.population
        obstacles = tuple(scene.obstacles.polygons) + walking_footprints(scene.boxes)
        specs[name] = SceneSpec(name, population, obstacles, tuple(scene.obstacles.bounds_m),
                                scene.map_urdf, scene.ground_urdf, max_concurrent(population) + 1)
        mine, why = build_episodes(name, population, cfg.episodes, first_index=len(episodes))
        episodes += mine
        for reason, count in {**dataset.skipped, **why}.items():
            skipped[reason] = skipped.get(reason, 0) + count
        views[name] = _scene_view(name, dataset.scene_cfg, data_root, obstacles, tuple(scene.obstacles.bounds_m))
        log.info("scene %s (%s): %d %s episodes (%s)", name, dataset.location, len(mine), cfg.episodes.split, why)
    return specs, views, episodes, skipped


def _scene_view(name: str, scene_cfg: DictConfig, data_root: Path, obstacles: tuple, bounds: tuple) -> SceneView:
    image = homography = None
    if scene_cfg.reference_image and scene_cfg.homography:
        image = plt.imread(data_root / scene_cfg.reference_image)
        homography = scene_homography(scene_cfg, data_root)
    return SceneView(name, image, homography, obstacles, bounds)


def _check_checkpoints(entries: Sequence[PolicyEntry], camera: CameraSpec, datasets: Sequence[EvalDataset],
                       split: str) -> None:
    """Fail before any episode runs if a checkpoint cannot be read, expects another camera, or trained
    on the pedestrians evaluated."""
    for entry in entries:
        if entry.checkpoint is not None:
            from train.checkpoint import read_checkpoint  # torch: only with a checkpoint

            ckpt = read_checkpoint(entry.checkpoint)
            check_camera(ckpt.inputs, camera, entry.checkpoint)
            check_unseen(entry.checkpoint, ckpt.seen, datasets, split)


def run_evaluation(cfg: DictConfig, out_dir: Path) -> EvaluationResult:
    """Evaluate every requested policy on every episode and write the report into ``out_dir``."""
    started = time.perf_counter()
    validate_evaluate_config(cfg)
    entries = policy_entries(cfg)
    reference = choose_reference(cfg.report.reference, [e.label for e in entries], "report.reference")
    camera = CameraSpec.from_config(cfg.camera)
    data_root = resolve_data_root(cfg.data_root)
    datasets = open_datasets(cfg, data_root)
    _check_checkpoints(entries, camera, datasets, cfg.episodes.split)
    scenes, views, episodes, skipped = prepare_scenes(cfg, datasets, data_root)
    videos = frozenset(e.index for name in scenes for e in [x for x in episodes if x.scene == name][: cfg.report.videos])
    spec = EvalSpec(
        scenes=scenes, episodes=tuple(episodes), policies={e.label: e for e in entries}, rules=episode_rules(cfg),
        camera=camera, humans=OmegaConf.to_object(cfg.humans), planner=OmegaConf.to_object(cfg.planner),
        social_radii_m=tuple(cfg.metrics.social_radii_m), social_costs=tuple(cfg.metrics.social_costs),
        video_episodes=videos, video_every=cfg.report.video_every,
    )
    tasks = [Task(e.label, episode.index) for episode in episodes for e in entries]
    records: list[EpisodeRecord] = []
    with tqdm(total=len(tasks), unit="episode", desc="evaluate", disable=not cfg.progress, dynamic_ncols=True) as bar, \
            contextlib.closing(run_tasks(spec, tasks, cfg.workers)) as results:  # closed at once on Ctrl-C
        for record in results:
            records.append(record)
            bar.update(1)
    order = {e.label: i for i, e in enumerate(entries)}
    records.sort(key=lambda r: (order[r.policy], r.episode))
    boot = bootstrap_spec(cfg)
    intervals = policy_intervals(episode_values(records, episodes, list(order), METRIC_KEYS), boot)
    result = EvaluationResult(Path(out_dir), episodes, records, summarise(records, list(order)), intervals, boot,
                              skipped, {d.name: d.location for d in datasets})
    result.files = write_report(result, cfg, entries, reference, views, scenes)
    result.wall_s = time.perf_counter() - started
    return result


def write_report(
    result: EvaluationResult, cfg: DictConfig, entries: Sequence[PolicyEntry], reference: str | None,
    views: dict[str, SceneView], scenes: dict[str, SceneSpec],
) -> list[Path]:
    """Write the report directory (``reference``: the row the others are compared with); returns the files."""
    out = result.out_dir
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "config.yaml", out / "episodes.csv"]
    files[0].write_text(OmegaConf.to_yaml(cfg, resolve=True))
    write_episodes_csv(files[1], result.records, result.episodes, {e.label: e.checkpoint for e in entries})
    labels = [e.label for e in entries]
    figures: list[tuple[str, str]] = []
    if cfg.report.plots and result.records:
        (out / "plots").mkdir(exist_ok=True)
        for name, view in views.items():
            path = out / "plots" / f"trajectories_{name}.png"
            trajectories_figure(path, view, result.episodes, result.records, labels)
            figures.append((f"{name}: trajectories per policy (green: success)", f"plots/{path.name}"))
        metrics_figure(out / "plots" / "metrics.png", result.summary, entries)
        figures.append(("Main metrics per policy (dots: paper)", "plots/metrics.png"))
    files += [out / f for _, f in figures]
    files += _write_videos(result, cfg, views, scenes, figures)
    note = (f"CPU seconds of the worker process per episode (PyBullet rendering included); {cfg.workers} "
            "worker(s) on a machine shared with other jobs, so these are indicative.")
    data = episode_values(result.records, result.episodes, labels, METRIC_KEYS)
    intervals_note = bootstrap_note(result.bootstrap, len(result.episodes), paired=False)
    tables = [*build_tables(result.summary, result.intervals, entries, intervals_note),
              *paired_tables(data, reference, [e.label for e in entries if e.checkpoint], result.bootstrap),
              per_scene_table(data, result.bootstrap, "[low, high]: the same bootstrap over the scene's episodes."),
              throughput_table(result.summary, entries, note)]
    preamble, title = _preamble(result, cfg, len(entries), reference), "Closed-loop evaluation"
    terms = definitions(cfg.metrics.social_radii_m, cfg.metrics.social_costs, cfg.humans.body_radius_m,
                        cfg.episodes.success_radius_m, result.bootstrap)
    (out / "report.md").write_text(to_markdown(title, preamble, tables, figures, terms))
    (out / "report.html").write_text(to_html(title, preamble, tables, figures, terms))
    return [out / "report.md", out / "report.html", *files]


def _preamble(result: EvaluationResult, cfg: DictConfig, policies: int, reference: str | None) -> str:
    """The report's opening lines: the episodes, the rules, what the numbers are, where the rest is."""
    skipped = ", ".join(f"{n} {why}" for why, n in sorted(result.skipped.items()) if n) or "none"
    ep = cfg.episodes
    sources = ", ".join(f"{scene} ({location})" for scene, location in result.datasets.items())
    return (
        f"{len(result.episodes)} episodes ({ep.split} split of {sources}; pedestrians not evaluated: "
        f"{skipped}), {policies} policies, {ep.rate_hz:g} Hz control, success radius {ep.success_radius_m} m, "
        f"time limit {ep.time_limit_factor:g} x GT duration + {ep.time_limit_extra_s:g} s, max speed "
        f"{ep.max_speed_mps} m/s, episodes end on success: {ep.end_on_success}.\n"
        f"Every value: mean over episodes [{result.bootstrap.confidence:.0%} bootstrap interval]; "
        + (f"every policy compared with {reference}, paired over the same episodes (Difference to {reference}).\n"
           if reference is not None else "no reference policy to compare with (cv not evaluated; report.reference).\n")
        + "Resolved config: config.yaml; per-episode numbers: episodes.csv (python -m evaluate.compare compares saved "
        "reports)."
    )


def _write_videos(
    result: EvaluationResult, cfg: DictConfig, views: dict[str, SceneView], scenes: dict[str, SceneSpec],
    figures: list[tuple[str, str]],
) -> list[Path]:
    recorded = [r for r in result.records if len(r.video_steps)]
    if not recorded:
        return []
    (result.out_dir / "videos").mkdir(exist_ok=True)
    replays = {name: CrowdReplay(s.population) for name, s in scenes.items()}
    paths = []
    for record in recorded:
        episode = result.episodes[record.episode]
        safe = record.policy.replace("[", "_").replace("]", "").replace("'", "x")
        path = result.out_dir / "videos" / f"{episode.scene}_{episode.ped_id:04d}_{safe}.gif"
        write_episode_gif(path, views[episode.scene], episode, record, replays[episode.scene],
                          cfg.episodes.success_radius_m, cfg.humans.body_radius_m, cfg.camera.hfov_deg,
                          cfg.report.video_width_px)
        figures.append((f"{episode.scene} pedestrian {episode.ped_id}: {record.policy}", f"videos/{path.name}"))
        paths.append(path)
    return paths
