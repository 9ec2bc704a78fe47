"""The datasets an evaluation runs on: each factory dataset's manifest gives its split and its crowd.

``datasets.root`` + ``datasets.names`` name factory datasets (default ``outputs/datasets/hotel-real``
and ``eth-real``, the factory's default ``out_dir``). :func:`open_dataset`, for each:

1. reads its ``manifest.json``: the factory run's recorded ``config`` and the sha256 of every raw
   input (``inputs``);
2. refuses it, with one line, unless it replays real pedestrians (``agents=real``) and was made
   with this evaluation's camera, bodies and rate (``camera.*``, ``humans.*``, ``episodes.rate_hz``);
3. loads its scene (the recorded ``config.scene``) from ``data_root`` and refuses it when a raw
   input's sha256 is not the recorded one (tracks, map, homography or geometry changed since);
4. builds the crowd with the factory's own code, :func:`factory.run.pipeline.build_population` on
   the recorded config — the same pedestrians, posed and split as the factory wrote them — and
   checks that the trajectories in the dataset's shards of the evaluated split are exactly that
   split's pedestrians here.

:func:`check_unseen` refuses a checkpoint that trained on the pedestrians an evaluation would use.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig

from common.errors import ConfigError, InputFileError
from common.hashing import sha256_file
from common.storage import Location, is_file, join
from factory.dataset.manifest import MANIFEST_NAME, read_manifest, recorded_config
from factory.dataset.reader import select_shards
from factory.run.pipeline import build_population
from factory.scene.load import Scene, load_scene
from factory.sources.population import PosedTrack
from train.index import resolve_dataset, scan_shard

if TYPE_CHECKING:
    from train.checkpoint import SeenDataset

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvalDataset:
    """A factory dataset opened for evaluation.

    Attributes:
        location: its directory (or URL).
        manifest_sha256: sha256 of its ``manifest.json`` (what checkpoints record of a dataset).
        scene_cfg: the scene config it was made with (a ``SceneConfig`` node).
        scene: that scene, loaded from ``data_root`` (tracks, obstacles, URDFs).
        population: everyone it replays, posed and split by the factory's code.
        split_seed, test_fraction: how its factory run drew the split.
        skipped: pedestrians the factory does not replay (too few observations), reason -> count.
    """

    location: str
    manifest_sha256: str
    scene_cfg: DictConfig
    scene: Scene
    population: tuple[PosedTrack, ...]
    split_seed: int
    test_fraction: float
    skipped: dict[str, int]

    @property
    def name(self) -> str:
        """The scene's name."""
        return self.scene.name


def _locations(cfg: DictConfig) -> list[Location]:
    """The evaluated dataset directories (``datasets.names`` under ``datasets.root``).

    Raises:
        ConfigError: two of them are the same directory.
    """
    found = [resolve_dataset(cfg.datasets.root, name) for name in cfg.datasets.names]
    if len({str(p) for p in found}) != len(found):
        raise ConfigError("datasets.names", f"a dataset is listed twice: {', '.join(map(str, found))}")
    return found


def open_datasets(cfg: DictConfig, data_root: Path) -> list[EvalDataset]:
    """Open every evaluated dataset (:func:`open_dataset`), one per scene.

    Raises:
        ConfigError: two datasets of one scene.
    """
    datasets = [open_dataset(location, cfg, data_root) for location in _locations(cfg)]
    names = [d.name for d in datasets]
    for name in names:
        if names.count(name) > 1:
            both = ", ".join(d.location for d in datasets if d.name == name)
            raise ConfigError("datasets.names", f"two datasets of scene {name}: {both} (evaluate one per scene)")
    return datasets


def open_dataset(location: Location, cfg: DictConfig, data_root: Path) -> EvalDataset:
    """Read, check and load one dataset (see the module docstring).

    Raises:
        InputFileError: no manifest, a manifest this code cannot read, a raw input that changed, or
            shards whose split is not the one the factory's code draws here.
        ConfigError: the dataset was made with another camera, bodies or rate than this evaluation
            (naming the key), or it replays no real pedestrians (``datasets.names``).
    """
    where = join(location, MANIFEST_NAME)
    if not is_file(where):
        raise InputFileError(location, "no manifest.json, not a finished factory dataset (make it with "
                                       "python -m factory.run, or set datasets.root / datasets.names)")
    manifest = read_manifest(location)
    recorded = recorded_config(manifest, where, purpose="evaluate")
    _check_matches(recorded, cfg, str(location))
    scene = load_scene(recorded.scene, data_root)
    _check_inputs(manifest.get("inputs", {}), scene.inputs, str(location), data_root)
    population, _, skipped = build_population(recorded, scene)
    dataset = EvalDataset(
        location=str(location), manifest_sha256=sha256_file(where), scene_cfg=recorded.scene, scene=scene,
        population=tuple(population), split_seed=int(recorded.seed), test_fraction=float(recorded.test_fraction),
        skipped=dict(skipped),
    )
    _check_split(manifest, dataset, cfg.episodes.split, recorded)
    return dataset


def _check_matches(recorded: DictConfig, cfg: DictConfig, location: str) -> None:
    """The dataset's agents, camera, bodies and rate must be this evaluation's."""
    if recorded.agents != "real":
        raise ConfigError("datasets.names", f"{location} holds agents={recorded.agents} trajectories; the evaluator "
                                            "replays real pedestrians (name a <scene>-real dataset)")
    pairs = [(f"{group}.{key}", recorded[group][key], cfg[group][key])
             for group in ("camera", "humans") for key in cfg[group] if key in recorded[group]]
    pairs.append(("episodes.rate_hz", recorded.rate_hz, cfg.episodes.rate_hz))
    for key, theirs, ours in pairs:
        if not _same(theirs, ours):
            raise ConfigError(key, f"{location} was made with {key.split('.')[-1]}={theirs}, this evaluation has "
                                   f"{ours} (set {key}={theirs}, or evaluate a dataset made with {ours})")


def _same(a: Any, b: Any) -> bool:
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return float(a) == float(b)
    return a == b


def _check_inputs(recorded: dict[str, str], now: dict[str, str], location: str, data_root: Path) -> None:
    """Every raw input (tracks, map, homography, geometry) must be the one the dataset was made from."""
    for name in sorted(set(recorded) | set(now)):
        theirs, ours = recorded.get(name, "not read"), now.get(name, "not read")
        if theirs != ours:
            raise InputFileError(
                name, f"sha256 {ours[:12]} (data_root {data_root}) is not the {theirs[:12]} that {location} was made "
                      "from: point data_root at the raw data of that dataset, or re-render it")


def _check_split(manifest: dict[str, Any], dataset: EvalDataset, split: str, recorded: DictConfig) -> None:
    """The shards of ``split`` hold exactly this population's ``split`` pedestrians (all of them unless
    the factory run selected some: ``select``)."""
    ours = {p.key: p.split for p in dataset.population}
    stored: set[str] = set()
    for entry in select_shards(manifest, split=split):
        url = str(join(dataset.location, entry["name"]))
        for ref in scan_shard(url):
            if ours.get(ref.key) != split:
                found = f"in the {ours[ref.key]} split" if ref.key in ours else "not a pedestrian"
                raise InputFileError(url, f"{ref.key} is in the dataset's {split} split but {found} of scene "
                                          f"{dataset.name} here (factory code changed since? re-render the dataset)")
            stored.add(ref.key)
    selected = recorded.select.ped_ids is not None or recorded.select.max_pedestrians is not None
    missing = sorted(k for k, s in ours.items() if s == split and k not in stored)
    if missing and not selected:
        raise InputFileError(join(dataset.location, MANIFEST_NAME), f"{len(missing)} {split}-split pedestrians of scene "
                             f"{dataset.name} are not in its shards (first: {missing[0]}); re-render the dataset")


def check_unseen(checkpoint: str, seen: Sequence[SeenDataset] | None, datasets: Sequence[EvalDataset],
                 split: str) -> None:
    """Refuse to evaluate a checkpoint on pedestrians it may have trained on; warn if it cannot tell.

    For every evaluated dataset and every dataset split the checkpoint read of the same scene:
    its split must have been drawn the same way (seed and test fraction: otherwise its train split
    may hold this split's pedestrians), and it must not be the evaluated split itself (the same
    dataset, or another rendering of the same scene's pedestrians).

    Raises:
        ConfigError: naming ``checkpoint``.
    """
    if seen is None:
        log.warning("%s does not record what it trained on (a version-1 checkpoint): cannot check that it never "
                    "saw the evaluated %s pedestrians", checkpoint, split)
        return
    for dataset in datasets:
        for read in (s for s in seen if dataset.name in s.scenes):
            origin = f"{checkpoint} trained ({read.stage}) on the {read.split} split of {read.location}"
            if (read.split_seed, read.test_fraction) != (dataset.split_seed, dataset.test_fraction):
                raise ConfigError("checkpoint", f"{origin}, drawn with seed {read.split_seed} / test_fraction "
                                  f"{read.test_fraction}; {dataset.location} draws scene {dataset.name}'s split with "
                                  f"{dataset.split_seed} / {dataset.test_fraction}, so its {split} split may hold "
                                  "pedestrians the checkpoint trained on")
            if read.split == split:
                same = "this very dataset" if read.manifest_sha256 == dataset.manifest_sha256 else "the same pedestrians"
                raise ConfigError("checkpoint", f"{origin} ({same}): evaluating {dataset.location}'s {split} split "
                                  "would measure pedestrians it trained on (episodes.split=test)")
