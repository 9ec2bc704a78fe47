"""Run (policy, episode) tasks: inline (workers=1) or in worker processes, one PyBullet world each.

Each worker holds one :class:`SceneRuntime` at a time (replay, policies, obstacle contact, and the
PyBullet :class:`~factory.render.world.World` when a task needs depth). Tasks are submitted grouped by
scene, so a worker builds each scene's runtime about once; the world is built only for depth
policies and for the episodes recorded as videos, and closed when the worker moves on.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.errors import FactoryError
from common.processes import run_in_pool
from evaluate.driver_noise import DriverNoise
from evaluate.episodes import run_episode
from evaluate.metrics import ObstacleContact, standard_measures
from evaluate.policies import PlannerConfig, Policy, PolicyContext
from evaluate.replay import CrowdReplay
from evaluate.types import EpisodeRecord, EpisodeRules, EpisodeSpec, PolicyEntry
from factory.config import HumansConfig
from factory.render.camera import CameraSpec
from factory.render.world import World
from factory.sources.population import PosedTrack

log = logging.getLogger(__name__)


class EvaluationFailed(FactoryError):
    """A task raised, or a worker process died."""


@dataclass(frozen=True)
class SceneSpec:
    """A scene as the workers need it (picklable).

    Attributes:
        name: scene name.
        population: every replayed pedestrian (the evaluated one is excluded per episode).
        obstacles: polygons that block walking, (K, 2) world metres.
        bounds_m: (xmin, xmax, ymin, ymax), metres.
        map_urdf, ground_urdf: the scene's URDFs (for the World).
        max_humans: body pool size (most pedestrians present at once, plus the agent).
    """

    name: str
    population: tuple[PosedTrack, ...]
    obstacles: tuple[np.ndarray, ...]
    bounds_m: tuple[float, float, float, float]
    map_urdf: Path
    ground_urdf: Path
    max_humans: int


@dataclass(frozen=True)
class EvalSpec:
    """Everything a worker needs (picklable, sent once per worker).

    Attributes:
        scenes: name -> scene.
        episodes: all episodes, by index.
        policies: label -> entry (each builds its policy: ``entry.make``).
        rules: episode rules.
        camera: the depth camera; humans: the bodies.
        planner: the global path settings of the scene contexts.
        social_radii_m, social_costs: social score circles.
        video_episodes: indices of the episodes recorded as videos; video_every: steps per frame.
        keep_depth: render and keep every step's depth view in the records (:mod:`evaluate.rollouts`).
        label_policy: label (in ``policies``) of a policy asked at every step of every task what it would do
            (:func:`evaluate.episodes.run_episode`), or None.
        driver_noise: noise added to every task's policy velocity (:mod:`evaluate.driver_noise`), or None.
    """

    scenes: dict[str, SceneSpec]
    episodes: tuple[EpisodeSpec, ...]
    policies: dict[str, PolicyEntry]
    rules: EpisodeRules
    camera: CameraSpec
    humans: HumansConfig
    planner: PlannerConfig
    social_radii_m: tuple[float, ...]
    social_costs: tuple[float, ...]
    video_episodes: frozenset[int] = frozenset()
    video_every: int = 2
    keep_depth: bool = False
    label_policy: str | None = None
    driver_noise: DriverNoise | None = None


@dataclass(frozen=True)
class Task:
    """Run policy ``policy`` (a label) on episode ``episode`` (an index)."""

    policy: str
    episode: int


@dataclass
class SceneRuntime:
    """One scene inside one worker: replay, policies, contact test and (lazily) the world."""

    spec: EvalSpec
    scene: SceneSpec
    replay: CrowdReplay = field(init=False)
    context: PolicyContext = field(init=False)
    contact: ObstacleContact = field(init=False)
    policies: dict[str, Policy] = field(default_factory=dict)
    world: World | None = None

    def __post_init__(self) -> None:
        radius = self.spec.humans.body_radius_m
        self.replay = CrowdReplay(self.scene.population)
        self.context = PolicyContext(
            self.scene.name, self.scene.obstacles, self.scene.bounds_m, radius, self.spec.rules.max_speed_mps,
            self.spec.planner, self.spec.camera,
        )
        self.contact = ObstacleContact(self.scene.obstacles, radius)

    def policy(self, label: str) -> Policy:
        if label not in self.policies:
            entry = self.spec.policies[label]
            extra = {} if entry.checkpoint is None else {"checkpoint": entry.checkpoint}
            self.policies[label] = entry.make(label=entry.label, context=self.context, **extra)
        return self.policies[label]

    def get_world(self) -> World:
        if self.world is None:
            self.world = World(
                camera=self.spec.camera, humans_cfg=self.spec.humans,
                map_urdfs=(self.scene.map_urdf,), ground_urdf=self.scene.ground_urdf,
                max_humans=self.scene.max_humans,
            )
        return self.world

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None


class EvalWorker:
    """Runs tasks in one process, keeping the runtime of the current scene."""

    def __init__(self, spec: EvalSpec) -> None:
        self.spec = spec
        self._runtime: SceneRuntime | None = None

    def run(self, task: Task) -> EpisodeRecord:
        episode = self.spec.episodes[task.episode]
        if self._runtime is None or self._runtime.scene.name != episode.scene:
            self.close()
            self._runtime = SceneRuntime(self.spec, self.spec.scenes[episode.scene])
        runtime = self._runtime
        policy = runtime.policy(task.policy)
        video = self.spec.video_every if episode.index in self.spec.video_episodes else 0
        world = runtime.get_world() if (policy.needs_depth or video or self.spec.keep_depth) else None
        measures = standard_measures(
            runtime.context.body_radius_m, self.spec.rules, self.spec.social_radii_m, self.spec.social_costs,
            runtime.contact, self.spec.camera.hfov_deg, self.spec.camera.max_range_m,
        )
        labeller = runtime.policy(self.spec.label_policy) if self.spec.label_policy else None
        return run_episode(episode, policy, runtime.replay, self.spec.rules, measures, world, video,
                           self.spec.keep_depth, labeller, self.spec.driver_noise)

    def close(self) -> None:
        if self._runtime is not None:
            self._runtime.close()
            self._runtime = None


def _describe(spec: EvalSpec, task: Task) -> str:
    episode = spec.episodes[task.episode]
    return f"{task.policy} on {episode.scene} pedestrian {episode.ped_id}"


# ---- process-pool plumbing: one EvalWorker per process -------------------------------------------
_WORKER: EvalWorker | None = None


def _init_worker(spec: EvalSpec) -> None:
    global _WORKER
    from common.logs import configure_worker_logging

    configure_worker_logging()
    _WORKER = EvalWorker(spec)


def _run_in_worker(task: Task) -> EpisodeRecord:
    if _WORKER is None:
        raise RuntimeError("worker not initialised")
    return _WORKER.run(task)


def run_tasks(spec: EvalSpec, tasks: Sequence[Task], workers: int) -> Iterator[EpisodeRecord]:
    """Yield the record of every task as it finishes (in task order when ``workers == 1``).

    Raises:
        EvaluationFailed: a task raised (named with its policy, scene and pedestrian) or a worker died.
    """
    if not tasks:
        return
    if workers == 1:
        worker = EvalWorker(spec)
        try:
            for task in tasks:
                yield _guarded(spec, task, lambda t=task: worker.run(t))
        finally:
            worker.close()
        return
    context = multiprocessing.get_context("spawn")  # never fork a process that may hold a client
    # Ctrl-C: the workers ignore it, this process stops them; closing: so does a task's failure, before the
    # pool's exit would wait for the rest
    with ProcessPoolExecutor(min(workers, len(tasks)), mp_context=context, initializer=_init_worker,
                             initargs=(spec,)) as pool, \
            contextlib.closing(run_in_pool(pool, lambda t: pool.submit(_run_in_worker, t), tasks)) as finished:
        for task, future, _ in finished:
            yield _guarded(spec, task, future.result)


def _guarded(spec: EvalSpec, task: Task, call: Callable[[], EpisodeRecord]) -> EpisodeRecord:
    try:
        return call()
    except FactoryError as exc:
        raise EvaluationFailed(f"{_describe(spec, task)} failed: {exc}") from exc
    except Exception as exc:
        raise EvaluationFailed(f"{_describe(spec, task)} failed: {type(exc).__name__}: {exc}") from exc
