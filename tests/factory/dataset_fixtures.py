"""Small, valid factory datasets built with the project's own writer code, and ways to damage them.

``build_dataset`` writes shards with :class:`~factory.dataset.shards.ShardFile` from
:func:`~factory.dataset.samples.encode_sample` payloads and a manifest with
:func:`~factory.dataset.manifest.build_manifest` + :func:`~factory.dataset.shards.write_atomic`, exactly as a factory
run does. The depth frames are synthetic but look like rendered ones (a flat floor seen from eye
height, walls, a few people, saturation at ``max_range_m``), so PNG sizes and decode costs are
realistic.

:func:`downgrade_dataset` rewrites a dataset as the factory wrote it before sample schema 2 (``depth.png``
members without the ``socnav-depth`` chunk, ``schema: 1``), to test that every reader still reads those.

The corruption helpers rewrite a shard member by member (``read_members`` / ``write_members``) and,
on request, refresh the shard's ``bytes``/``sha256`` in the manifest so that only a content check
can see the damage.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import struct
import tarfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from common.hashing import sha256_file
from factory.dataset.manifest import MANIFEST_NAME, build_manifest, manifest_bytes, read_manifest, totals
from factory.dataset.samples import (
    DEPTH_EXT,
    DEPTH_TEXT_KEYWORD,
    LEGACY_DEPTH_EXT,
    META_EXT,
    SCHEMA_VERSION,
    SampleMeta,
    encode_sample,
    sample_key,
)
from factory.dataset.shards import ShardFile, split_member_name, write_atomic
from factory.render.camera import CameraSpec, depth_to_mm

TINY_CAMERA: Final = CameraSpec(width_px=32, height_px=24)  # fast tests; paper camera is 320x240
PAPER_CAMERA: Final = CameraSpec()  # 320x240, 135 deg, 7 m (DeepSocNav paper)
WALL_HEIGHT_M: Final = 2.0  # SceneConfig.obstacle_height_m default
PERSON_HEIGHT_M: Final = 1.75  # HumansConfig.height_m default
PERSON_RADIUS_M: Final = 0.2  # HumansConfig.body_radius_m default
# (source, split, samples) per shard of the default test dataset: two train shards of one group,
# a test shard and a synthetic shard, so per-group numbering and totals are exercised.
DEFAULT_LAYOUT: Final = (("real", "train", 3), ("real", "train", 2), ("real", "test", 2), ("synthetic", "train", 2))

Member = tuple[str, bytes]  # (tar member name, payload)


@dataclass(frozen=True)
class DatasetSpec:
    """What :func:`build_dataset` writes.

    Attributes:
        scene: scene name (prefix of shard names and keys).
        layout: (source, split, number of samples) per shard, in writing order.
        camera: depth camera (image size, range).
        frames_range: (min, max) frames per trajectory, inclusive.
        rate_hz: frame grid rate.
        png_compression: zlib level of the depth PNGs (factory default 3).
        seed: RNG seed (same spec -> same bytes).
    """

    scene: str = "hotel"
    layout: tuple[tuple[str, str, int], ...] = DEFAULT_LAYOUT
    camera: CameraSpec = TINY_CAMERA
    frames_range: tuple[int, int] = (4, 9)
    rate_hz: float = 10.0
    png_compression: int = 3
    seed: int = 0


def _row_tangents(camera: CameraSpec) -> np.ndarray:
    """(H,) tangent of the elevation of each pixel row (TinyRenderer row sampling), > 0 above the axis."""
    tan_half_v = math.tan(math.radians(camera.vfov_deg) / 2.0)
    rows = np.arange(camera.height_px, dtype=np.float64)
    return (1.0 - 2.0 * (rows + 1.0) / camera.height_px) * tan_half_v


def synthetic_depth_mm(n_frames: int, camera: CameraSpec, rng: np.random.Generator) -> np.ndarray:
    """Rendered-looking depth frames: floor, a wall line, 0-3 people walking across the view.

    Returns:
        (n_frames, H, W) uint16 millimetres, saturated at ``max_range_m``.
    """
    h, w = camera.height_px, camera.width_px
    focal_px = w / 2.0 / math.tan(math.radians(camera.hfov_deg) / 2.0)
    tan_up = _row_tangents(camera)[None, :, None]  # (1, H, 1)
    cols = np.arange(w, dtype=np.float64)[None, None, :]  # (1, 1, W)
    t = np.arange(n_frames, dtype=np.float64)[:, None, None]  # (N, 1, 1)
    depth = np.broadcast_to(camera.ground_depth_m().astype(np.float64), (n_frames, h, w)).copy()
    # A wall whose distance changes along the image and drifts as the walker moves.
    wall = rng.uniform(2.5, 9.0) + rng.uniform(-3, 3) * cols / w + rng.uniform(-0.1, 0.1) * t
    wall = np.maximum(wall, 0.5)
    on_wall = tan_up <= (WALL_HEIGHT_M - camera.eye_height_m) / wall
    depth = np.where(on_wall, np.minimum(depth, wall), depth)
    for _ in range(rng.integers(0, 4)):
        dist = rng.uniform(0.8, 6.5) + rng.uniform(-0.05, 0.05) * t  # (N, 1, 1)
        centre = rng.uniform(0, w) + rng.uniform(-2, 2) * t * w / 100
        half_px = PERSON_RADIUS_M * focal_px / dist
        offset = (cols - centre) / half_px  # -1..1 across the body
        body = (np.abs(offset) < 1.0) & (tan_up <= (PERSON_HEIGHT_M - camera.eye_height_m) / dist)
        body &= tan_up >= -camera.eye_height_m / dist
        surface = dist - PERSON_RADIUS_M * np.sqrt(np.clip(1.0 - offset**2, 0.0, 1.0))
        depth = np.where(body, np.minimum(depth, surface), depth)
    return np.stack([depth_to_mm(frame, camera.max_range_m) for frame in depth])


def trajectory_meta(
    scene: str, source: str, split: str, ped_id: int, depth_mm: np.ndarray, camera: CameraSpec,
    rate_hz: float, first_frame: int, rng: np.random.Generator,
) -> dict[str, Any]:
    """A valid ``meta.json`` dict for one trajectory (schema in :mod:`factory.dataset.samples`)."""
    n = depth_mm.shape[0]
    frames = np.arange(first_frame, first_frame + n)
    heading = rng.uniform(-math.pi, math.pi)
    speed = rng.uniform(0.8, 1.6)
    times = frames / rate_hz
    start = rng.uniform(-5, 5, size=2)
    x = start[0] + speed * math.cos(heading) * (times - times[0])
    y = start[1] + speed * math.sin(heading) * (times - times[0])
    return {
        "schema": SCHEMA_VERSION, "scene": scene, "source": source, "split": split, "ped_id": ped_id,
        "group_id": -1 if ped_id % 3 else ped_id, "goal_m": [float(x[-1]), float(y[-1])],
        "outcome": "replayed" if source == "real" else "goal", "rate_hz": float(rate_hz), "n_frames": n,
        "width_px": camera.width_px, "height_px": camera.height_px, "hfov_deg": float(camera.hfov_deg),
        "max_range_m": float(camera.max_range_m), "eye_height_m": float(camera.eye_height_m),
        "frame": [int(f) for f in frames], "t_s": [float(v) for v in times],
        "x_m": x.tolist(), "y_m": y.tolist(),
        "vx_mps": [speed * math.cos(heading)] * n, "vy_mps": [speed * math.sin(heading)] * n,
        "heading_rad": [heading] * n,
        "min_depth_m": (depth_mm.reshape(n, -1).min(axis=1) / 1000.0).tolist(),
    }


def content_config(spec: DatasetSpec) -> dict[str, Any]:
    """The slice of a factory content config the checker reads (scene name, camera, rate)."""
    return {"scene": {"name": spec.scene}, "camera": asdict(spec.camera), "rate_hz": spec.rate_hz, "agents": "mixed"}


def build_dataset(out_dir: Path, spec: DatasetSpec = DatasetSpec()) -> Path:
    """Write a finished dataset (shards + manifest) into ``out_dir`` (created); returns it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(spec.seed)
    entries, next_index, next_ped = [], {}, {"real": 0, "synthetic": 0}
    for source, split, count in spec.layout:
        k = next_index.get((source, split), 0)
        next_index[(source, split)] = k + 1
        name = f"{spec.scene}-{source}-{split}-{k:06d}.tar"
        shard, frames = ShardFile(out_dir / name), 0
        for _ in range(count):
            ped_id = next_ped[source]
            next_ped[source] += 1
            n = int(rng.integers(spec.frames_range[0], spec.frames_range[1] + 1))
            depth = synthetic_depth_mm(n, spec.camera, rng)
            meta = trajectory_meta(spec.scene, source, split, ped_id, depth, spec.camera, spec.rate_hz,
                                   int(rng.integers(0, 500)), rng)
            payloads = encode_sample(SampleMeta.from_dict(meta), depth, spec.png_compression)
            shard.write_sample(sample_key(spec.scene, source, ped_id), payloads)
            frames += n
        shard.commit()
        path = out_dir / name
        entries.append({"name": name, "scene": spec.scene, "source": source, "split": split, "samples": count,
                        "frames": frames, "bytes": path.stat().st_size, "sha256": sha256_file(path)})
    manifest = build_manifest(content_config(spec), {"ewap_dataset/seq_hotel/obsmat.txt": "0" * 64}, entries, {})
    write_atomic(out_dir / MANIFEST_NAME, manifest_bytes(manifest))
    return out_dir


# ---- corruption helpers ---------------------------------------------------------------------------


def read_members(tar_path: Path) -> list[Member]:
    """Every member of a tar as (name, payload), in order (read in memory, nothing extracted)."""
    with tarfile.open(tar_path, mode="r:") as tar:
        return [(m.name, tar.extractfile(m).read() if m.isfile() else b"") for m in tar.getmembers()]


def write_members(tar_path: Path, members: Sequence[Member]) -> None:
    """(Re)write a tar of regular files with the factory's fixed member metadata."""
    with tarfile.open(tar_path, mode="w", format=tarfile.USTAR_FORMAT) as tar:
        for name, data in members:
            info = tarfile.TarInfo(name)
            info.size, info.mtime, info.mode = len(data), 0, 0o444
            tar.addfile(info, io.BytesIO(data))


def refresh_manifest_entry(dataset: Path, name: str) -> None:
    """Set a shard's ``bytes`` and ``sha256`` in the manifest to the file's (counts untouched)."""
    manifest = read_manifest(dataset)
    for entry in manifest["shards"]:
        if entry["name"] == name:
            path = dataset / name
            entry.update(bytes=path.stat().st_size, sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    manifest["totals"] = totals(manifest["shards"])
    write_atomic(dataset / MANIFEST_NAME, manifest_bytes(manifest))


def rewrite_shard(
    dataset: Path, name: str, edit: Callable[[list[Member]], list[Member]], refresh_manifest: bool = True
) -> None:
    """Re-tar shard ``name`` with ``edit(members)``; by default refresh its manifest hash and size."""
    path = dataset / name
    write_members(path, edit(read_members(path)))
    if refresh_manifest:
        refresh_manifest_entry(dataset, name)


def as_schema_1(members: list[Member]) -> list[Member]:
    """A shard's members as the factory wrote them before schema 2: ``<key>.depth.png`` holding cv2's PNG
    (the ``socnav-depth`` chunk taken out again) and a ``meta.json`` saying ``schema: 1``."""
    out = []
    for name, data in members:
        key, ext = split_member_name(name)
        if ext == DEPTH_EXT:
            name, data = f"{key}.{LEGACY_DEPTH_EXT}", _without_depth_text(data)
        elif ext == META_EXT:
            meta = json.loads(data)
            meta["schema"] = 1
            data = SampleMeta.from_dict(meta).to_json()
        out.append((name, data))
    return out


def _without_depth_text(png: bytes) -> bytes:
    pos, kept = 8, [png[:8]]
    while pos < len(png):
        length, kind = struct.unpack_from(">I4s", png, pos)
        chunk = png[pos : pos + 12 + length]
        if not (kind == b"tEXt" and chunk[8:].startswith(DEPTH_TEXT_KEYWORD + b"\0")):
            kept.append(chunk)
        pos += 12 + length
    return b"".join(kept)


def downgrade_dataset(dataset: Path) -> Path:
    """Rewrite every shard of ``dataset`` in sample schema 1 (:func:`as_schema_1`), the manifest refreshed."""
    for entry in read_manifest(dataset)["shards"]:
        rewrite_shard(dataset, entry["name"], as_schema_1)
    return dataset


def edit_manifest(dataset: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    """Apply ``edit`` to the manifest dict in place and write it back canonically."""
    manifest = read_manifest(dataset)
    edit(manifest)
    write_atomic(dataset / MANIFEST_NAME, manifest_bytes(manifest))


def replace_member(dataset: Path, shard: str, name: str, edit: Callable[[bytes], bytes]) -> None:
    """Re-tar ``shard`` with member ``name``'s payload replaced by ``edit(payload)`` (manifest refreshed)."""
    found = []

    def swap(members: list[Member]) -> list[Member]:
        found.extend(n for n, _ in members if n == name)
        return [(n, edit(data) if n == name else data) for n, data in members]

    rewrite_shard(dataset, shard, swap)
    if not found:
        raise KeyError(f"{shard} has no member {name}")


def member_offset(tar_path: Path, name: str) -> tuple[int, int]:
    """(byte offset of member ``name``'s payload in the tar file, payload size)."""
    with tarfile.open(tar_path, mode="r:") as tar:
        info = tar.getmember(name)
        return info.offset_data, info.size
