"""The trajectory index: which samples a stage trains and validates on, read from metadata only.

A stage's datasets are filtered with the manifest (split, source, scene: :func:`factory.dataset.reader.select_shards`);
then each selected shard's ``meta.json`` members are read (tar headers are skipped over, depth PNGs are
never read), giving one :class:`TrajectoryRef` per pedestrian. Validation trajectories are a fixed
share of the train split chosen by a hash of the key (never the ``test`` split, which is the
evaluator's), so the held-out set does not change with the seed, the epoch or the data added.
"""

from __future__ import annotations

import hashlib
import json
import logging
import tarfile
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Optional

from common.errors import ConfigError, InputFileError
from common.hashing import unit_hash
from common.storage import Location, check_url, is_file, is_remote, join, open_binary, read_bytes
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.reader import select_shards
from factory.dataset.samples import META_EXT, SampleMeta
from factory.dataset.shards import split_member_name

log = logging.getLogger(__name__)
TRAIN_SPLIT: Final = "train"  # the factory's split names; "test" is reserved for the evaluator


@dataclass(frozen=True)
class TrajectoryRef:
    """One pedestrian trajectory in a shard (metadata only).

    Attributes:
        key: sample key, ``<scene>_<source>_<ped_id:06d>``.
        url: shard path (or fsspec URL).
        n_frames: frames in the trajectory.
        width_px, height_px: native frame size.
        max_range_m: d_max of its depth frames.
        box_m: (x_min, x_max, y_min, y_max) of its positions and goal, metres.
        shard_sha256: the shard's sha256 from its dataset's manifest ("" if unknown); keys the frame cache.
    """

    key: str
    url: str
    n_frames: int
    width_px: int
    height_px: int
    max_range_m: float
    box_m: tuple[float, float, float, float]
    shard_sha256: str = ""


@dataclass(frozen=True)
class DatasetInfo:
    """A dataset a stage reads, as its manifest describes it (recorded in checkpoints).

    Attributes:
        location: dataset dir or URL.
        manifest_sha256: sha256 of its ``manifest.json``.
        split_seed, test_fraction: the factory run's split (a seeded hash of scene, source and id).
        scenes: scenes of the shards read (train split, after the stage's source/scene filters).
    """

    location: str
    manifest_sha256: str
    split_seed: int
    test_fraction: float
    scenes: tuple[str, ...]


@dataclass(frozen=True)
class StageData:
    """The trajectories of one stage.

    Attributes:
        train: trajectories trained on (within ``max_trajectories``, after the validation hold-out and
            ``fraction``).
        val: held-out trajectories (within ``max_trajectories``).
        everything: every matching train-split trajectory (before budget, hold-out and ``fraction``).
        datasets: the datasets read (present ones), with their manifests' hashes and splits.
        missing: configured dataset dirs that do not exist (skipped).
    """

    train: tuple[TrajectoryRef, ...]
    val: tuple[TrajectoryRef, ...]
    everything: tuple[TrajectoryRef, ...]
    datasets: tuple[DatasetInfo, ...]
    missing: tuple[str, ...]

    @property
    def manifests(self) -> dict[str, str]:
        """{dataset dir or URL: sha256 of its manifest.json}."""
        return {d.location: d.manifest_sha256 for d in self.datasets}


def is_validation(key: str, val_fraction: float) -> bool:
    """Whether a train-split trajectory is held out for validation (fixed per key)."""
    return unit_hash(f"val:{key}") < val_fraction


def in_fraction(key: str, fraction: float) -> bool:
    """Whether a trajectory is in the first ``fraction`` of the data (e.g. halfPreTrain's half)."""
    return fraction >= 1.0 or unit_hash(f"subset:{key}") < fraction


def _lowest_subset_hashes(refs: Sequence[TrajectoryRef], count: int) -> list[TrajectoryRef]:
    """The ``count`` trajectories of lowest subset hash (the hash of :func:`in_fraction`), in stored order."""
    keep = {r.key for r in sorted(refs, key=lambda r: unit_hash(f"subset:{r.key}"))[:count]}
    return [r for r in refs if r.key in keep]


def budgeted(refs: Sequence[TrajectoryRef], max_trajectories: Optional[int]) -> list[TrajectoryRef]:
    """The ``max_trajectories`` trajectories of lowest subset hash (all when ``None``), in stored order."""
    if max_trajectories is None or max_trajectories >= len(refs):
        return list(refs)
    return _lowest_subset_hashes(refs, max_trajectories)


def fraction_of(refs: Sequence[TrajectoryRef], fraction: float, budget: bool) -> list[TrajectoryRef]:
    """The first ``fraction`` of ``refs`` by subset hash, in stored order.

    Without a budget this is the fixed hash threshold of :func:`in_fraction` (adding data never
    changes which old trajectories are in); within a budget (already the lowest hashes) it is the
    ``round(fraction * len(refs))`` lowest, so halfPreTrain keeps half of the budget.
    """
    if fraction >= 1.0:
        return list(refs)
    if not budget:
        return [r for r in refs if in_fraction(r.key, fraction)]
    return _lowest_subset_hashes(refs, round(fraction * len(refs)))


def _meta_ref(key: str, parsed: dict[str, Any], url: str, shard_sha256: str) -> TrajectoryRef:
    where = f"{key}.{META_EXT}"
    try:
        meta = SampleMeta.from_dict(parsed)
        xs = [*meta.x_m.tolist(), meta.goal_m[0]]
        ys = [*meta.y_m.tolist(), meta.goal_m[1]]
        ref = TrajectoryRef(
            key=key, url=url,
            n_frames=int(meta.n_frames), width_px=int(meta.width_px), height_px=int(meta.height_px),
            max_range_m=float(meta.max_range_m), box_m=(min(xs), max(xs), min(ys), max(ys)),
            shard_sha256=shard_sha256,
        )
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise InputFileError(url, f"{where}: meta.json lacks a usable field ({exc!r})") from None
    if len(meta.x_m) != ref.n_frames or len(meta.vx_mps) != ref.n_frames:
        raise InputFileError(url, f"{where}: per-frame lists disagree with n_frames={ref.n_frames}")
    return ref


def _open_tar(url: str, stack: ExitStack) -> tarfile.TarFile:
    """A seekable tar reader: plain ``tarfile`` for a local path, over ``fsspec.open(url, "rb")`` for a URL."""
    if not is_remote(url):
        return stack.enter_context(tarfile.open(url, mode="r:"))
    handle = stack.enter_context(open_binary(url))
    return stack.enter_context(tarfile.open(fileobj=handle, mode="r:"))


def scan_shard(url: str, shard_sha256: str = "") -> list[TrajectoryRef]:
    """Read every ``meta.json`` of a shard (local path or URL), in stored order (depth payloads are seeked over);
    ``shard_sha256`` (its manifest entry's) is recorded in each ref."""
    refs = []
    try:
        with ExitStack() as stack:
            tar = _open_tar(url, stack)
            for member in tar:
                key, ext = split_member_name(member.name)
                if not member.isfile() or ext != META_EXT:
                    continue
                meta = json.loads(tar.extractfile(member).read().decode("utf-8"))
                refs.append(_meta_ref(key, meta, url, shard_sha256))
    except (OSError, tarfile.TarError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(url, f"cannot read shard ({exc})") from None
    return refs


def resolve_dataset(root: str, name: str) -> Location:
    """A dataset dir from a name relative to ``data.root`` or an absolute path; either may be an fsspec
    URL (``data.root=s3://bucket/datasets`` + ``hotel-real``, or a URL as the name)."""
    if is_remote(name):
        return name.rstrip("/")
    path = Path(name).expanduser()
    if not path.is_absolute() and is_remote(root):
        return join(root, name)
    return (path if path.is_absolute() else Path(root).expanduser() / path).resolve()


def scan_datasets(
    dirs: Sequence[Location], source: Optional[str], scenes: Optional[Sequence[str]]
) -> tuple[list[TrajectoryRef], tuple[DatasetInfo, ...]]:
    """Train-split trajectories of existing datasets matching the filters, and what each dataset is."""
    refs: list[TrajectoryRef] = []
    infos: list[DatasetInfo] = []
    for root in dirs:
        manifest = read_manifest(root)
        read = [e for e in select_shards(manifest, split=TRAIN_SPLIT, source=source)
                if scenes is None or e["scene"] in scenes]
        for entry in read:
            refs.extend(scan_shard(str(join(root, entry["name"])), str(entry.get("sha256") or "")))
        infos.append(_dataset_info(root, manifest, read))
    return refs, tuple(infos)


def _dataset_info(root: Location, manifest: dict[str, Any], read: Sequence[dict[str, Any]]) -> DatasetInfo:
    try:
        seed, fraction = int(manifest["config"]["seed"]), float(manifest["config"]["test_fraction"])
    except (KeyError, TypeError, ValueError):
        raise InputFileError(join(root, MANIFEST_NAME), "config lacks the split's seed / test_fraction") from None
    sha = hashlib.sha256(read_bytes(join(root, MANIFEST_NAME))).hexdigest()
    return DatasetInfo(location=str(root), manifest_sha256=sha, split_seed=seed, test_fraction=fraction,
                       scenes=tuple(sorted({e["scene"] for e in read})))


def _check_urls(stage_name: str, data_cfg: Any, names: Sequence[str]) -> None:
    """A URL in ``data.root`` or a stage's datasets must name a protocol fsspec can open here."""
    if is_remote(data_cfg.root):
        check_url(data_cfg.root, "data.root")
    for name in names:
        if is_remote(name):
            check_url(name, f"stages.{stage_name}.datasets")


def stage_data(stage_name: str, stage: Any, data_cfg: Any) -> StageData:
    """Index one stage's configured datasets (missing dirs are skipped and reported).

    Args:
        stage_name: ``pretrain`` or ``finetune`` (for messages).
        stage: a :class:`~train.config.StageConfig` node.
        data_cfg: the ``data`` node (``root``, ``val_fraction``).
    """
    _check_urls(stage_name, data_cfg, stage.datasets)
    dirs = [resolve_dataset(data_cfg.root, name) for name in stage.datasets]
    present = [d for d in dirs if is_file(join(d, MANIFEST_NAME))]
    missing = tuple(str(d) for d in dirs if d not in present)
    if missing and stage.enabled:
        log.warning("%s: dataset(s) not found, skipped: %s", stage_name, ", ".join(missing))
    refs, datasets = scan_datasets(present, stage.source, None if stage.scenes is None else list(stage.scenes))
    seen: set[str] = set()
    for ref in refs:
        if ref.key in seen:
            raise ConfigError(f"stages.{stage_name}.datasets", f"trajectory {ref.key} is in two datasets (or shards)")
        seen.add(ref.key)
    cap = getattr(stage, "max_trajectories", None)
    pool = budgeted(refs, cap)
    capped = len(pool) < len(refs)
    val = tuple(r for r in pool if is_validation(r.key, data_cfg.val_fraction))
    val_keys = {r.key for r in val}
    rest = [r for r in pool if r.key not in val_keys]
    train = tuple(fraction_of(rest, stage.fraction, budget=capped))
    if capped:
        log.info("%s: budget of %d of %d trajectories (stages.%s.max_trajectories)", stage_name, cap, len(refs),
                 stage_name)
    return StageData(train=train, val=val, everything=tuple(refs), datasets=datasets, missing=missing)


def native_camera(refs: Sequence[TrajectoryRef]) -> tuple[int, int, float]:
    """The (height_px, width_px, max_range_m) every trajectory shares.

    Raises:
        ConfigError: datasets rendered with different cameras are mixed.
    """
    cams = {(r.height_px, r.width_px, r.max_range_m) for r in refs}
    if len(cams) != 1:
        raise ConfigError("stages", f"datasets mix camera sizes/ranges {sorted(cams)}; train on one camera")
    return cams.pop()
