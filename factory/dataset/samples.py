"""The shard sample schema: one WebDataset sample per pedestrian trajectory.

This is the single place the on-disk format is defined (the README repeats it for users).

A sample is a dict keyed by file extension (WebDataset convention), written as tar members
``<key>.depth.png`` and ``<key>.meta.json``:

``__key__``
    ``<scene>_<source>_<ped_id:06d>`` (no dots; unique within a dataset).
``depth.png``
    16-bit single-channel PNG, shape ``(n_frames * height_px, width_px)``: the pedestrian's
    first-person depth frames stacked vertically in time order (frame ``i`` is rows
    ``i*height_px .. (i+1)*height_px``). Values are **planar depth in millimetres** (distance along
    the optical axis), rounded; anything at or beyond ``max_range_m`` (nothing hit) reads exactly
    ``max_range_m * 1000``. The paper's normalised pixel ``p = d / d_max if d < d_max else 1`` is
    exactly ``depth_mm / (max_range_m * 1000)``. Lossless: decode with
    ``cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)`` or ``np.asarray(PIL.Image.open(...))`` — *not*
    with an 8-bit image decoder (WebDataset's ``.decode("l")`` etc. would truncate it).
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
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from typing import Any, Final, get_type_hints

import cv2
import numpy as np

SCHEMA_VERSION: Final = 1
DEPTH_EXT: Final = "depth.png"
META_EXT: Final = "meta.json"
SAMPLE_EXTS: Final = (DEPTH_EXT, META_EXT)  # every sample has exactly these members
SOURCES: Final = ("real", "synthetic")
SPLITS: Final = ("train", "test")
OUTCOMES: Final = {"real": ("replayed",), "synthetic": ("goal", "timeout")}


def sample_key(scene: str, source: str, ped_id: int) -> str:
    """WebDataset key of one trajectory sample (no dots)."""
    return f"{scene}_{source}_{ped_id:06d}"


def _per_frame(dtype: type) -> Any:
    return field(metadata={"per_frame": dtype})


@dataclass(frozen=True, eq=False)
class SampleMeta:
    """One sample's ``meta.json`` (fields and units in the module docstring).

    Built by the factory's workers, checked by :mod:`factory.check.sample` (against these fields and
    their types), read by the trainer and ``factory.stats``. Per-frame fields are (n_frames,)
    arrays: ``frame`` int64, the others float64. :meth:`to_json` is the only encoder of the file.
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

    @property
    def key(self) -> str:
        return sample_key(self.scene, self.source, self.ped_id)

    def __eq__(self, other: object) -> bool:
        """Equal fields (per-frame arrays element by element)."""
        return isinstance(other, SampleMeta) and self.to_dict() == other.to_dict()

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: scalars as they are, ``goal_m`` and per-frame fields as lists."""
        out = {name: getattr(self, name) for name in SCALAR_FIELDS}
        out["goal_m"] = [float(v) for v in self.goal_m]
        out.update({name: np.asarray(getattr(self, name)).tolist() for name in PER_FRAME_FIELDS})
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
        return cls(**values)

    @classmethod
    def from_json(cls, data: bytes) -> SampleMeta:
        """Parse ``meta.json`` bytes (``json.loads`` only: nothing is unpickled or evaluated)."""
        return cls.from_dict(json.loads(data.decode("utf-8")))


PER_FRAME_FIELDS: Final = tuple(f.name for f in fields(SampleMeta) if "per_frame" in f.metadata)
SCALAR_FIELDS: Final = tuple(f.name for f in fields(SampleMeta) if f.name not in PER_FRAME_FIELDS)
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
    if depth_mm.dtype != np.uint16:
        raise TypeError(f"depth_mm must be uint16, got {depth_mm.dtype}")
    if meta.n_frames != n or meta.height_px != h or meta.width_px != w:
        raise ValueError("meta n_frames/height_px/width_px disagree with the depth array")
    # The Up filter decodes ~1.6x faster than libpng's adaptive choice (mostly Paeth for 16-bit depth)
    # for +2% bytes (measured on Hotel renders); any filter and level is lossless.
    params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    ok, png = cv2.imencode(".png", depth_mm.reshape(n * h, w), params)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return {DEPTH_EXT: png.tobytes(), META_EXT: meta.to_json()}


def decode_depth_png(data: bytes, n_frames: int, height_px: int, width_px: int) -> np.ndarray:
    """Decode ``depth.png`` bytes into (n_frames, H, W) uint16 millimetres.

    Raises:
        ValueError: not a 16-bit single-channel PNG of the expected shape.
    """
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError("depth.png does not decode as PNG")
    if img.dtype != np.uint16 or img.ndim != 2:
        raise ValueError(f"depth.png must be 16-bit single-channel, got {img.dtype} with shape {img.shape}")
    if img.shape != (n_frames * height_px, width_px):
        raise ValueError(f"depth.png has shape {img.shape}, expected {(n_frames * height_px, width_px)}")
    return img.reshape(n_frames, height_px, width_px)


def decode_sample(payloads: dict[str, bytes]) -> Trajectory:
    """Inverse of :func:`encode_sample` (never unpickles; JSON and PNG only)."""
    meta = SampleMeta.from_json(payloads[META_EXT])
    depth = decode_depth_png(payloads[DEPTH_EXT], meta.n_frames, meta.height_px, meta.width_px)
    return Trajectory(meta=meta, depth_mm=depth)
