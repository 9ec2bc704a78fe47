"""The shard sample schema: one WebDataset sample per pedestrian trajectory.

This is the single place the on-disk format is defined (the README repeats it for users).

A sample is a dict keyed by file extension (WebDataset convention), written as tar members
``<key>.depth.png16`` and ``<key>.meta.json`` (schema 2):

``__key__``
    ``<scene>_<source>_<ped_id:06d>`` (no dots; unique within a dataset).
``depth.png16``
    A 16-bit single-channel PNG file, shape ``(n_frames * height_px, width_px)``: the pedestrian's
    first-person depth frames stacked vertically in time order (frame ``i`` is rows
    ``i*height_px .. (i+1)*height_px``). Values are **planar depth in millimetres** (distance along
    the optical axis), rounded; anything at or beyond ``max_range_m`` (nothing hit) reads exactly
    ``max_range_m * 1000``. The paper's normalised pixel ``p = d / d_max if d < d_max else 1`` is
    exactly ``depth_mm / (max_range_m * 1000)``. A ``tEXt`` chunk after the header, keyword
    ``socnav-depth``, holds ``{"max_range_m": ..., "n_frames": ...}`` (JSON), so the member decodes
    on its own into frames and ``p`` (:func:`decode_depth`, the WebDataset handlers of
    :mod:`factory.dataset.reader`). The extension is not ``png`` on purpose: WebDataset's image
    decoders (``.decode("torchrgb")``, ``"l"``, ``"rgb"``, ``"pil"``...) claim ``*.png`` and would
    turn the 16-bit depth into 8-bit grey or colour without a word; they leave ``depth.png16`` as
    bytes. Lossless: ``cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)`` or ``np.asarray(PIL.Image.open(...))``.
``meta.json``
    UTF-8 JSON object, keys sorted, no spaces, written and read through :class:`SampleMeta`.
    Scalars: ``schema`` (int, this format's version), ``scene``, ``source`` (``"real"`` | ``"synthetic"``), ``split`` (``"train"`` | ``"test"``), ``ped_id`` (int),
    ``group_id`` (int, -1 = none), ``goal_m`` ([Gx, Gy] world metres), ``outcome``
    (``"replayed"`` for real tracks, ``"goal"`` | ``"timeout"`` for synthetic agents), ``rate_hz``,
    ``n_frames``, ``width_px``, ``height_px``, ``hfov_deg``, ``max_range_m``, ``eye_height_m``.
    Per-frame lists, each of length ``n_frames``, in time order: ``frame`` (int, index on the
    factory grid, consecutive), ``t_s`` (= frame / rate_hz), ``x_m``, ``y_m`` (world position),
    ``vx_mps``, ``vy_mps`` (world velocity at that frame; the *next* step's velocity the policy
    learns is entry ``i + 1``), ``heading_rad`` (body/camera yaw, world frame, counter-clockwise
    from +x), ``min_depth_m`` (smallest depth in the frame, metres).
    Optional, both or neither (:data:`LABEL_FIELDS`): ``target_vx_mps``, ``target_vy_mps``, per frame, the
    world velocity an expert chose in the state of that frame while another policy drove the walker
    (DAgger-style labels, :mod:`evaluate.rollouts` with ``rollouts.label_policy``); the trainer's target for
    the window ending at frame ``i`` is then entry ``i`` instead of ``v_{i+1}``. The factory never writes them.

Schema 1 (datasets made before the member was renamed) is read everywhere a dataset is read (the
reader, ``factory.check``, the trainer, ``factory.stats``, the evaluator): its depth member is
``<key>.depth.png``, the same PNG without the ``socnav-depth`` chunk, and its ``meta.json`` says
``schema: 1``. The factory writes schema 2 only.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from typing import Any, Final, get_type_hints

import cv2
import numpy as np

SCHEMA_VERSION: Final = 2  # what the factory writes
DEPTH_EXT: Final = "depth.png16"  # schema 2
LEGACY_DEPTH_EXT: Final = "depth.png"  # schema 1: claimed by WebDataset's image decoders, hence renamed
META_EXT: Final = "meta.json"
DEPTH_EXTS: Final = {1: LEGACY_DEPTH_EXT, 2: DEPTH_EXT}  # the depth member of each readable schema
SAMPLE_EXTS: Final = (DEPTH_EXT, META_EXT)  # a written sample has exactly these members
MEMBER_EXTS: Final = (DEPTH_EXT, LEGACY_DEPTH_EXT, META_EXT)  # the members of any readable sample
DEPTH_TEXT_KEYWORD: Final = b"socnav-depth"  # the depth PNG's tEXt chunk (schema 2)
_PNG_SIGNATURE: Final = b"\x89PNG\r\n\x1a\n"
_IHDR_END: Final = len(_PNG_SIGNATURE) + 8 + 13 + 4  # signature, then IHDR: length, type, 13 bytes, CRC
SOURCES: Final = ("real", "synthetic")
SPLITS: Final = ("train", "test")
OUTCOMES: Final = {"real": ("replayed",), "synthetic": ("goal", "timeout")}


def sample_key(scene: str, source: str, ped_id: int) -> str:
    """WebDataset key of one trajectory sample (no dots)."""
    return f"{scene}_{source}_{ped_id:06d}"


def sample_exts(schema: int) -> tuple[str, str]:
    """The members of a sample of ``schema`` (1 or 2): (depth, meta) extensions.

    Raises:
        ValueError: a schema this code cannot read.
    """
    if schema not in DEPTH_EXTS:
        raise ValueError(f"sample schema {schema!r} is not one this code reads ({', '.join(map(str, DEPTH_EXTS))})")
    return DEPTH_EXTS[schema], META_EXT


def _per_frame(dtype: type) -> Any:
    return field(metadata={"per_frame": dtype})


def _label(dtype: type) -> Any:
    return field(default=None, metadata={"per_frame": dtype, "label": True})


@dataclass(frozen=True, eq=False)
class SampleMeta:
    """One sample's ``meta.json`` (fields and units in the module docstring).

    Built by the factory's workers, checked by :mod:`factory.check.sample` (against these fields and
    their types), read by the trainer and ``factory.stats``. Per-frame fields are (n_frames,)
    arrays: ``frame`` int64, the others float64; the optional labels are None when absent (and then not
    written). :meth:`to_json` is the only encoder of the file.
    """

    schema: int
    scene: str
    source: str
    split: str
    ped_id: int
    group_id: int
    goal_m: tuple[float, float]
    outcome: str
    rate_hz: float
    n_frames: int
    width_px: int
    height_px: int
    hfov_deg: float
    max_range_m: float
    eye_height_m: float
    frame: np.ndarray = _per_frame(np.int64)
    t_s: np.ndarray = _per_frame(np.float64)
    x_m: np.ndarray = _per_frame(np.float64)
    y_m: np.ndarray = _per_frame(np.float64)
    vx_mps: np.ndarray = _per_frame(np.float64)
    vy_mps: np.ndarray = _per_frame(np.float64)
    heading_rad: np.ndarray = _per_frame(np.float64)
    min_depth_m: np.ndarray = _per_frame(np.float64)
    target_vx_mps: np.ndarray | None = _label(np.float64)
    target_vy_mps: np.ndarray | None = _label(np.float64)

    @property
    def key(self) -> str:
        return sample_key(self.scene, self.source, self.ped_id)

    @property
    def labels_mps(self) -> np.ndarray | None:
        """(n_frames, 2) the expert's velocities (``target_vx_mps``, ``target_vy_mps``), or None without labels."""
        if self.target_vx_mps is None or self.target_vy_mps is None:
            return None
        return np.stack([self.target_vx_mps, self.target_vy_mps], axis=-1)

    def __eq__(self, other: object) -> bool:
        """Equal fields (per-frame arrays element by element)."""
        return isinstance(other, SampleMeta) and self.to_dict() == other.to_dict()

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: scalars as they are, ``goal_m`` and per-frame fields as lists."""
        out = {name: getattr(self, name) for name in SCALAR_FIELDS}
        out["goal_m"] = [float(v) for v in self.goal_m]
        out.update({name: np.asarray(getattr(self, name)).tolist() for name in PER_FRAME_FIELDS})
        out.update({name: np.asarray(getattr(self, name)).tolist() for name in LABEL_FIELDS
                    if getattr(self, name) is not None})
        return out

    def to_json(self) -> bytes:
        """The ``meta.json`` bytes (sorted keys, no spaces, no NaN)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")

    @classmethod
    def from_dict(cls, meta: dict[str, Any]) -> SampleMeta:
        """From a parsed ``meta.json`` object (its fields are not range-checked: :mod:`factory.check` does).

        Raises:
            KeyError: a field is missing; TypeError / ValueError: a field has the wrong shape.
        """
        values = {name: meta[name] for name in SCALAR_FIELDS}
        x, y = meta["goal_m"]
        values["goal_m"] = (float(x), float(y))
        for name in PER_FRAME_FIELDS:
            values[name] = np.asarray(meta[name], dtype=PER_FRAME_DTYPES[name])
        for name in LABEL_FIELDS:
            if name in meta:
                values[name] = np.asarray(meta[name], dtype=PER_FRAME_DTYPES[name])
        return cls(**values)

    @classmethod
    def from_json(cls, data: bytes) -> SampleMeta:
        """Parse ``meta.json`` bytes (``json.loads`` only: nothing is unpickled or evaluated)."""
        return cls.from_dict(json.loads(data.decode("utf-8")))


PER_FRAME_FIELDS: Final = tuple(f.name for f in fields(SampleMeta) if "per_frame" in f.metadata
                                and "label" not in f.metadata)  # the required ones
LABEL_FIELDS: Final = tuple(f.name for f in fields(SampleMeta) if "label" in f.metadata)  # optional, both or neither
SCALAR_FIELDS: Final = tuple(f.name for f in fields(SampleMeta) if "per_frame" not in f.metadata)
SCALAR_TYPES: Final[dict[str, type]] = {name: get_type_hints(SampleMeta)[name] for name in SCALAR_FIELDS}
PER_FRAME_DTYPES: Final[dict[str, type]] = {
    f.name: f.metadata["per_frame"] for f in fields(SampleMeta) if "per_frame" in f.metadata
}


@dataclass(frozen=True)
class Trajectory:
    """One pedestrian's rendered trajectory, decoded.

    Attributes:
        meta: its ``meta.json``.
        depth_mm: (n_frames, height_px, width_px) uint16 millimetres.
    """

    meta: SampleMeta
    depth_mm: np.ndarray

    @property
    def key(self) -> str:
        return self.meta.key


def encode_sample(meta: SampleMeta, depth_mm: np.ndarray, png_compression: int) -> dict[str, bytes]:
    """Encode one trajectory into tar member payloads ``{extension: bytes}``.

    Args:
        meta: its ``meta.json`` record; ``n_frames``, ``height_px`` and ``width_px`` must match.
        depth_mm: (n_frames, H, W) uint16 millimetres.
        png_compression: zlib level 0-9 (any level is lossless).
    """
    n, h, w = depth_mm.shape
    if meta.n_frames != n or meta.height_px != h or meta.width_px != w:
        raise ValueError("meta n_frames/height_px/width_px disagree with the depth array")
    return {DEPTH_EXT: encode_depth_png(depth_mm, meta.max_range_m, png_compression), META_EXT: meta.to_json()}


def encode_depth_png(depth_mm: np.ndarray, max_range_m: float, png_compression: int) -> bytes:
    """The ``depth.png16`` member: (n_frames, H, W) uint16 millimetres stacked into a 16-bit PNG, with its
    ``socnav-depth`` chunk (``max_range_m``, ``n_frames``) right after the header."""
    n, h, w = depth_mm.shape
    if depth_mm.dtype != np.uint16:
        raise TypeError(f"depth_mm must be uint16, got {depth_mm.dtype}")
    # The Up filter decodes ~1.6x faster than libpng's adaptive choice (mostly Paeth for 16-bit depth)
    # for +2% bytes (measured on Hotel renders); any filter and level is lossless.
    params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    ok, png = cv2.imencode(".png", depth_mm.reshape(n * h, w), params)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    text = json.dumps({"max_range_m": max_range_m, "n_frames": n}, sort_keys=True, separators=(",", ":"))
    data = png.tobytes()
    return data[:_IHDR_END] + _png_chunk(b"tEXt", DEPTH_TEXT_KEYWORD + b"\0" + text.encode()) + data[_IHDR_END:]


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _png_chunks(data: bytes) -> Iterator[tuple[bytes, bytes]]:
    """(type, body) of a PNG's chunks, up to its first IDAT (CRCs are :mod:`factory.check`'s business)."""
    pos = len(_PNG_SIGNATURE)
    while pos + 8 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        if kind == b"IDAT":
            return
        yield kind, data[pos + 8 : pos + 8 + length]
        pos += 12 + length


def depth_text(data: bytes) -> dict[str, Any] | None:
    """The ``socnav-depth`` tEXt chunk of a schema-2 depth PNG, parsed (``json.loads``), or None if absent."""
    for kind, body in _png_chunks(data):
        keyword, _, text = body.partition(b"\0")
        if kind == b"tEXt" and keyword == DEPTH_TEXT_KEYWORD:
            value = json.loads(text.decode("latin-1"))
            return value if isinstance(value, dict) else None
    return None


def decode_depth_png(data: bytes, n_frames: int, height_px: int, width_px: int, name: str = DEPTH_EXT) -> np.ndarray:
    """Decode depth PNG bytes (either schema's) into (n_frames, H, W) uint16 millimetres.

    Raises:
        ValueError: not a 16-bit single-channel PNG of the expected shape (messages name the member ``name``).
    """
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{name} does not decode as PNG")
    if img.dtype != np.uint16 or img.ndim != 2:
        raise ValueError(f"{name} must be 16-bit single-channel, got {img.dtype} with shape {img.shape}")
    if img.shape != (n_frames * height_px, width_px):
        raise ValueError(f"{name} has shape {img.shape}, expected {(n_frames * height_px, width_px)}")
    return img.reshape(n_frames, height_px, width_px)


def decode_depth(data: bytes) -> tuple[np.ndarray, float]:
    """A schema-2 ``depth.png16`` member on its own (no ``meta.json`` needed).

    Returns:
        ((n_frames, H, W) uint16 millimetres, max_range_m), from the PNG and its ``socnav-depth`` chunk.

    Raises:
        ValueError: no ``socnav-depth`` chunk (a schema-1 ``depth.png`` has none), or a bad image.
    """
    text = depth_text(data)
    if text is None or not {"n_frames", "max_range_m"} <= set(text):
        raise ValueError(f"{DEPTH_EXT} has no {DEPTH_TEXT_KEYWORD.decode()} chunk (frame count and range)")
    n_frames = text["n_frames"]
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if type(n_frames) is not int or n_frames < 1 or img is None or img.dtype != np.uint16 or img.ndim != 2 \
            or img.shape[0] % n_frames:
        raise ValueError(f"{DEPTH_EXT} is not a 16-bit single-channel stack of its n_frames = {n_frames!r} frames")
    return img.reshape(n_frames, img.shape[0] // n_frames, img.shape[1]), float(text["max_range_m"])


def decode_sample(payloads: dict[str, bytes]) -> Trajectory:
    """Inverse of :func:`encode_sample`, for either schema (never unpickles; JSON and PNG only).

    ``payloads`` may hold more than the sample's members (a WebDataset sample's ``__key__``...).
    """
    meta = SampleMeta.from_json(payloads[META_EXT])
    ext, _ = sample_exts(meta.schema)
    depth = decode_depth_png(payloads[ext], meta.n_frames, meta.height_px, meta.width_px, ext)
    return Trajectory(meta=meta, depth_mm=depth)
