"""``python -m evaluate.rollouts``: a policy's closed-loop episodes recorded as a training dataset.

Every episode of ``episodes.split`` (default ``train``, ``conf/rollouts.yaml``) of each dataset in
``datasets.names`` is run exactly as :mod:`evaluate.episodes` runs it — the policy (default ORCA) replaces one
pedestrian among everyone else's non-reactive ground-truth replay, at 10 Hz, under the same rules, with
its depth view rendered at every step — and written as one trajectory sample of the factory's schema
(:mod:`factory.dataset.samples`): the agent's positions, headings and velocities (``np.gradient`` of the
positions, as every factory track's: the trainer's target ``v_{t+1}`` is then the mean of the steps the
policy chose at ``t`` and ``t + 1``), the goal and the depth frames. So a network can imitate an expert in the states the evaluation puts it in:
where the recorded humans avoided each other, the agent here has to do all of the avoiding itself, as a
policy does closed loop. Samples are ``source: synthetic`` (a simulated walker), ``outcome`` ``goal``
(it reached its goal) or ``timeout``; ``ped_id`` is the replaced pedestrian's plus ``rollouts.id_offset``
(default 0: a stage's datasets may not share a sample key, so two rollouts of one scene trained on together,
such as an expert's and a DAgger round's, need different offsets), ``group_id`` that pedestrian's.

With ``rollouts.label_policy`` (a second policy of ``policies``, e.g. ``policies=[deepsocnav,orca]
rollouts.label_policy=orca checkpoint=...``) the other policy drives and the label policy is asked at every
step what it would do in the agent's state; its answers are the samples' ``target_vx_mps`` /
``target_vy_mps``, which the trainer then imitates instead of the driver's own steps: DAgger's aggregation
(Ross et al. 2011), the expert labelling the states the learner reaches. With ``rollouts.driver_noise.std_mps``
> 0 the driver's velocity is perturbed at every step (:mod:`evaluate.driver_noise`) and, without a label
policy, its clean choice is the label: DART (Laskey et al. 2017), the expert showing how it recovers from
being pushed off its path (``policies=[orca] rollouts.driver_noise.std_mps=0.25``: ``<dataset>-orca-noise0.25-train``).

Each dataset goes into ``<rollouts.out_root>/<dataset>-<name>`` (``out_root`` null = ``datasets.root``;
``name`` = ``rollouts.name``, else ``<policy>[-<label policy>][-noise<std>]-<split>``, e.g. ``hotel-real-orca-train``), one scene per dataset as the factory writes them: shards ``<scene>-synthetic-<split>-*.tar``
and a ``manifest.json`` whose ``config`` is the source dataset's (so its split, camera and scene
still describe it) plus ``config.rollouts`` (policy, its settings and checkpoint's sha256, the label
policy, the episode rules, the source manifest's sha256). The output directory follows the factory's life cycle (:mod:`factory.dataset.outdir`): blocks of
``rollouts.unit_episodes`` episodes are committed to ``.partial/`` as they finish, the same command
resumes an interrupted run, another config is refused unless ``rollouts.overwrite=true``, and the manifest
is written last. Episodes whose agent touched a pedestrian or an obstacle are kept and counted
(``warnings`` of the manifest, and the log).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from common.errors import ConfigError
from common.paths import resolve_data_root
from common.storage import base_name, is_remote, join, read_bytes
from evaluate.config import validate_evaluate_config
from evaluate.datasets import open_datasets
from evaluate.driver_noise import DriverNoise
from evaluate.episodes import episode_rules
from evaluate.evaluation import policy_entries, prepare_scenes
from evaluate.policies.deepsocnav import check_camera
from evaluate.types import EpisodeRecord, EpisodeSpec, PolicyEntry
from evaluate.workers import EvalSpec, Task, run_tasks
from factory.dataset.assemble import assemble_shards
from factory.dataset.manifest import MANIFEST_NAME, build_manifest, code_version, manifest_bytes, read_manifest
from factory.dataset.outdir import PARTIAL_DIR, OutDirState, exclusive_out_dir, prepare_out_dir
from factory.dataset.samples import SCHEMA_VERSION, SampleMeta, encode_sample, sample_key
from factory.dataset.shards import ShardFile, write_atomic
from factory.render.camera import CameraSpec
from factory.run.render_unit import unit_paths

log = logging.getLogger(__name__)

SOURCE: Final = "synthetic"  # a simulated walker, as the factory's random-goal agents
REACHED: Final = ("success", "arrived", "passed")  # end reasons written as outcome "goal"; else "timeout"


@dataclass
class RolloutsReport:
    """What one dataset's recording did (logged at the end, returned to tests).

    Attributes:
        out_dir: the dataset written.
        state: ``written``, ``resumed`` or ``already complete``.
        episodes, frames: samples and frames in it.
        ends: end reason -> episodes.
        with_pedestrian_contact, with_obstacle_contact: episodes whose agent touched one (kept).
        wall_s: wall time, seconds.
    """

    out_dir: Path
    state: str = ""
    episodes: int = 0
    frames: int = 0
    ends: dict[str, int] = field(default_factory=dict)
    with_pedestrian_contact: int = 0
    with_obstacle_contact: int = 0
    wall_s: float = 0.0

    def summary(self) -> str:
        ends = ", ".join(f"{n} {why}" for why, n in sorted(self.ends.items())) or "none"
        return (f"{self.state}: {self.episodes} episodes, {self.frames} frames (ends: {ends}; episodes with a "
                f"pedestrian contact: {self.with_pedestrian_contact}, with an obstacle contact: "
                f"{self.with_obstacle_contact}; kept) in {self.wall_s:.1f} s: {self.out_dir}")


def rollout_meta(episode: EpisodeSpec, record: EpisodeRecord, camera: CameraSpec, split: str,
                 id_offset: int = 0) -> SampleMeta:
    """The ``meta.json`` of one recorded episode (module docstring); ``ped_id`` = the episode's + ``id_offset``."""
    n = len(record.positions_m)
    if record.depth_mm.shape[0] != n or n < 2:
        raise RuntimeError(f"episode {episode.index}: {record.depth_mm.shape[0]} depth frames for {n} steps")
    velocity = np.gradient(record.positions_m.astype(np.float64), 1.0 / episode.rate_hz, axis=0)
    labels = record.label_velocities_mps.astype(np.float64) if len(record.label_velocities_mps) else None
    if labels is not None and len(labels) != n:
        raise RuntimeError(f"episode {episode.index}: {len(labels)} labels for {n} steps")
    frames = episode.first_frame + np.arange(n, dtype=np.int64)
    return SampleMeta(
        schema=SCHEMA_VERSION, scene=episode.scene, source=SOURCE, split=split, ped_id=episode.ped_id + id_offset,
        group_id=episode.group_id, goal_m=(float(episode.goal_m[0]), float(episode.goal_m[1])),
        outcome="goal" if record.end in REACHED else "timeout", rate_hz=episode.rate_hz, n_frames=n,
        width_px=camera.width_px, height_px=camera.height_px, hfov_deg=float(camera.hfov_deg),
        max_range_m=float(camera.max_range_m), eye_height_m=float(camera.eye_height_m), frame=frames,
        t_s=frames / episode.rate_hz, x_m=record.positions_m[:, 0].astype(np.float64),
        y_m=record.positions_m[:, 1].astype(np.float64), vx_mps=velocity[:, 0],
        vy_mps=velocity[:, 1], heading_rad=record.headings_rad.astype(np.float64),
        min_depth_m=record.depth_mm.reshape(n, -1).min(axis=1) / 1000.0,
        target_vx_mps=labels[:, 0] if labels is not None else None,
        target_vy_mps=labels[:, 1] if labels is not None else None,
    )


def _file_sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rollouts_dir(cfg: DictConfig, dataset_location: str, policy: str) -> Path:
    """Where one source dataset's rollouts go: ``<out_root>/<dataset>-<name>``, ``name`` being
    ``rollouts.name`` or ``<policy>[-<label policy>][-noise<std>]-<split>``.

    Raises:
        ConfigError: a remote ``out_root`` (rollouts are written locally; copy them up afterwards).
    """
    root = cfg.rollouts.out_root or cfg.datasets.root
    if is_remote(root):
        raise ConfigError("rollouts.out_root", f"{root} is remote; rollouts are written to a local directory")
    label, noise = cfg.rollouts.label_policy, float(cfg.rollouts.driver_noise.std_mps)
    parts = [policy, *([label] if label else []), *([f"noise{noise:g}"] if noise > 0 else []), cfg.episodes.split]
    name = cfg.rollouts.name or "-".join(parts)
    return Path(root).expanduser().resolve() / f"{base_name(dataset_location)}-{name}"


def _config_record(cfg: DictConfig, manifest: dict[str, Any], manifest_sha256: str, driver: PolicyEntry
                   ) -> dict[str, Any]:
    """The output manifest's ``config``: the source dataset's, plus what made the rollouts."""
    label = cfg.rollouts.label_policy
    made = {
        "policy": driver.name, "settings": OmegaConf.to_container(cfg.policies[driver.name], resolve=True),
        "checkpoint": driver.checkpoint and _file_sha256(driver.checkpoint),
        "label_policy": label,
        "label_settings": None if label is None else OmegaConf.to_container(cfg.policies[label], resolve=True),
        "episodes": OmegaConf.to_container(cfg.episodes, resolve=True),
        "planner": OmegaConf.to_container(cfg.planner, resolve=True),
        "source_manifest_sha256": manifest_sha256,
    }
    if cfg.rollouts.driver_noise.std_mps > 0:  # only then: datasets made before the setting keep their config
        made["driver_noise"] = OmegaConf.to_container(cfg.rollouts.driver_noise, resolve=True)
    return {**manifest["config"], "rollouts": made}


def driver_noise(cfg: DictConfig) -> DriverNoise | None:
    """``rollouts.driver_noise`` as settings, None when ``std_mps`` is 0.

    Raises:
        ConfigError: a negative or non-finite std or correlation time.
    """
    node = cfg.rollouts.driver_noise
    for key, value in (("std_mps", node.std_mps), ("correlation_s", node.correlation_s)):
        if not (value >= 0 and math.isfinite(value)):
            raise ConfigError(f"rollouts.driver_noise.{key}", f"must be a finite number >= 0, got {value}")
    if node.std_mps == 0:
        return None
    return DriverNoise(float(node.std_mps), float(node.correlation_s), int(node.seed))


def record_rollouts(cfg: DictConfig) -> list[RolloutsReport]:
    """Record every dataset's episodes (module docstring); one report per dataset.

    Raises:
        ConfigError: not exactly one driving policy, a label policy not among ``policies``, a bad
            ``rollouts`` setting (``driver_noise`` included), a checkpoint made for another camera.
        FactoryError: bad datasets (as the evaluator's), an output directory holding something else.
    """
    validate_evaluate_config(cfg)
    label = cfg.rollouts.label_policy
    if label is not None and label not in cfg.policies:
        raise ConfigError("rollouts.label_policy", f"{label!r} is not among policies={list(cfg.policies)} (add it)")
    entries = policy_entries(cfg)
    drivers = [e for e in entries if e.name != label]
    if len(drivers) != 1:
        raise ConfigError("policies", f"record one driving policy at a time (besides rollouts.label_policy), got "
                                      f"{[e.label for e in drivers]}")
    if cfg.rollouts.unit_episodes < 1:
        raise ConfigError("rollouts.unit_episodes", f"must be >= 1, got {cfg.rollouts.unit_episodes}")
    if cfg.rollouts.id_offset < 0:
        raise ConfigError("rollouts.id_offset", f"must be >= 0, got {cfg.rollouts.id_offset}")
    noise = driver_noise(cfg)
    driver = drivers[0]
    camera = CameraSpec.from_config(cfg.camera)
    if driver.checkpoint is not None:
        from train.checkpoint import read_checkpoint  # torch: only with a checkpoint

        check_camera(read_checkpoint(driver.checkpoint).inputs, camera, driver.checkpoint)
    data_root = resolve_data_root(cfg.data_root)
    datasets = open_datasets(cfg, data_root)
    scenes, _, episodes, _ = prepare_scenes(cfg, datasets, data_root)
    spec = EvalSpec(
        scenes=scenes, episodes=tuple(episodes), policies={e.label: e for e in entries}, rules=episode_rules(cfg),
        camera=camera, humans=OmegaConf.to_object(cfg.humans), planner=OmegaConf.to_object(cfg.planner),
        social_radii_m=tuple(cfg.metrics.social_radii_m), social_costs=tuple(cfg.metrics.social_costs),
        keep_depth=True, label_policy=label, driver_noise=noise,
    )
    reports = []
    for dataset in datasets:
        mine = [e for e in episodes if e.scene == dataset.name]
        out_dir = rollouts_dir(cfg, dataset.location, driver.label)
        manifest_data = read_bytes(join(dataset.location, MANIFEST_NAME))
        manifest = read_manifest(dataset.location)
        config = _config_record(cfg, manifest, hashlib.sha256(manifest_data).hexdigest(), driver)
        with exclusive_out_dir(out_dir):
            reports.append(_record_dataset(cfg, spec, driver.label, mine, out_dir, config, manifest["inputs"]))
        log.info("%s: %s", dataset.name, reports[-1].summary())
    return reports


def _record_dataset(cfg: DictConfig, spec: EvalSpec, policy: str, episodes: Sequence[EpisodeSpec], out_dir: Path,
                    config: dict[str, Any], inputs: dict[str, str]) -> RolloutsReport:
    started = time.perf_counter()
    report = RolloutsReport(out_dir)
    fingerprint = {"config": config, "code_version": code_version()}
    state = prepare_out_dir(out_dir, fingerprint, bool(cfg.rollouts.overwrite))
    if state is OutDirState.COMPLETE:
        report.state = "already complete"
        return _fill(report, read_manifest(out_dir), started)
    if not episodes:
        raise ConfigError("datasets.names", f"{out_dir.name}: no {cfg.episodes.split} episode to record")
    partial = out_dir / PARTIAL_DIR
    size = int(cfg.rollouts.unit_episodes)
    units = [list(episodes[i:i + size]) for i in range(0, len(episodes), size)]
    records = {k: json.loads(unit_paths(partial, k)[1].read_text()) for k in range(len(units))
               if all(p.is_file() for p in unit_paths(partial, k))}
    todo = [Task(policy, e.index) for k, unit in enumerate(units) if k not in records for e in unit]
    unit_of = {e.index: k for k, unit in enumerate(units) for e in unit}
    waiting: dict[int, dict[int, EpisodeRecord]] = {}
    with tqdm(total=len(episodes), unit="episode", desc=f"{out_dir.name}", disable=not cfg.progress,
              initial=len(episodes) - len(todo), dynamic_ncols=True) as bar, \
            contextlib.closing(run_tasks(spec, todo, cfg.workers)) as results:
        for record in results:
            k = unit_of[record.episode]
            waiting.setdefault(k, {})[record.episode] = record
            if len(waiting[k]) == len(units[k]):
                records[k] = _write_unit(partial, k, units[k], waiting.pop(k), spec.camera, cfg)
            bar.update(1)
    parts = [(unit_paths(partial, k)[0], records[k]) for k in range(len(units))]
    shards = assemble_shards(out_dir, episodes[0].scene, parts, 2000, 512 * 1024 * 1024)
    samples = [s for k in range(len(units)) for s in records[k]["samples"]]
    warnings = {"episodes_with_pedestrian_contact": sum(s["pedestrian_contact"] for s in samples),
                "episodes_with_obstacle_contact": sum(s["obstacle_contact"] for s in samples)}
    for reason in sorted({s["end"] for s in samples}):
        warnings[f"episodes_ended_{reason}"] = sum(s["end"] == reason for s in samples)
    manifest = build_manifest(config, inputs, shards, {}, warnings)
    write_atomic(out_dir / MANIFEST_NAME, manifest_bytes(manifest))
    shutil.rmtree(partial)
    report.state = "resumed" if len(todo) < len(episodes) else "written"
    return _fill(report, manifest, started)


def _write_unit(partial: Path, k: int, unit: Sequence[EpisodeSpec], done: dict[int, EpisodeRecord],
                camera: CameraSpec, cfg: DictConfig) -> dict[str, Any]:
    """Commit one unit's samples (``unit-<k>.tar``, then its record: the done marker); returns the record."""
    tar_path, record_path = unit_paths(partial, k)
    shard, samples = ShardFile(tar_path), []
    try:
        for episode in unit:
            record = done[episode.index]
            meta = rollout_meta(episode, record, camera, cfg.episodes.split, int(cfg.rollouts.id_offset))
            key = sample_key(episode.scene, SOURCE, meta.ped_id)
            payloads = encode_sample(meta, record.depth_mm, int(cfg.rollouts.png_compression))
            shard.write_sample(key, payloads)
            samples.append({"key": key, "source": SOURCE, "split": cfg.episodes.split, "frames": meta.n_frames,
                            "end": record.end,
                            "pedestrian_contact": bool(record.metrics.get("ped_collisions", 0.0) > 0),
                            "obstacle_contact": bool(record.metrics.get("obstacle_collisions", 0.0) > 0)})
        shard.commit()
    except BaseException:
        shard.abort()
        raise
    out = {"unit": k, "keys": [s["key"] for s in samples], "samples": samples}
    write_atomic(record_path, json.dumps(out, sort_keys=True).encode())
    return out


def _fill(report: RolloutsReport, manifest: dict[str, Any], started: float) -> RolloutsReport:
    report.episodes = manifest["totals"]["samples"]
    report.frames = manifest["totals"]["frames"]
    warnings = manifest["warnings"]
    report.ends = {k.removeprefix("episodes_ended_"): v for k, v in warnings.items() if k.startswith("episodes_ended_")}
    report.with_pedestrian_contact = warnings.get("episodes_with_pedestrian_contact", 0)
    report.with_obstacle_contact = warnings.get("episodes_with_obstacle_contact", 0)
    report.wall_s = time.perf_counter() - started
    return report


def main() -> None:
    """Console entry (``python -m evaluate.rollouts``): thin Hydra app over :func:`record_rollouts`."""
    from common.cli import hydra_app
    from evaluate.config import register_configs

    @hydra_app("rollouts", register_configs, log)
    def run(cfg: DictConfig) -> None:
        record_rollouts(cfg)

    run()


if __name__ == "__main__":
    main()
