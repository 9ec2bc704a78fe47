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
    UTF-8 JSON object. Scalars: ``schema`` (int, this format's version), ``scene``, ``source``
    (``"real"`` | ``"synthetic"``), ``split`` (``"train"`` | ``"test"``), ``ped_id`` (int),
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
from dataclasses import dataclass
from typing import Any, Final

import cv2
import numpy as np

SCHEMA_VERSION: Final = 1
DEPTH_EXT: Final = "depth.png"
META_EXT: Final = "meta.json"
SAMPLE_EXTS: Final = (DEPTH_EXT, META_EXT)  # every sample has exactly these members
PER_FRAME_FIELDS: Final = ("frame", "t_s", "x_m", "y_m", "vx_mps", "vy_mps", "heading_rad", "min_depth_m")
SCALAR_FIELDS: Final = (
    "schema", "scene", "source", "split", "ped_id", "group_id", "goal_m", "outcome", "rate_hz",
    "n_frames", "width_px", "height_px", "hfov_deg", "max_range_m", "eye_height_m",
)


def sample_key(scene: str, source: str, ped_id: int) -> str:
    """WebDataset key of one trajectory sample (no dots)."""
    return f"{scene}_{source}_{ped_id:06d}"


@dataclass(frozen=True)
class Trajectory:
    """One pedestrian's rendered trajectory, decoded.

    Attributes:
        meta: the ``meta.json`` dict (see module docstring).
        depth_mm: (n_frames, height_px, width_px) uint16 millimetres.
    """

    meta: dict[str, Any]
    depth_mm: np.ndarray

    @property
    def key(self) -> str:
        return sample_key(self.meta["scene"], self.meta["source"], self.meta["ped_id"])

    def normalised_depth(self) -> np.ndarray:
        """(n_frames, H, W) float32 ``p`` in [0, 1] (the paper's normalisation)."""
        return self.depth_mm.astype(np.float32) / np.float32(self.meta["max_range_m"] * 1000.0)

    def array(self, name: str) -> np.ndarray:
        """A per-frame field as a numpy array, e.g. ``array("x_m")`` -> (n_frames,)."""
        return np.asarray(self.meta[name])


def encode_sample(meta: dict[str, Any], depth_mm: np.ndarray, png_compression: int) -> dict[str, bytes]:
    """Encode one trajectory into tar member payloads ``{extension: bytes}``.

    Args:
        meta: scalar and per-frame fields (see module docstring); ``n_frames`` must match.
        depth_mm: (n_frames, H, W) uint16 millimetres.
        png_compression: zlib level 0-9 (any level is lossless).
    """
    n, h, w = depth_mm.shape
    if depth_mm.dtype != np.uint16:
        raise TypeError(f"depth_mm must be uint16, got {depth_mm.dtype}")
    if meta["n_frames"] != n or meta["height_px"] != h or meta["width_px"] != w:
        raise ValueError("meta n_frames/height_px/width_px disagree with the depth array")
    # The Up filter decodes ~1.6x faster than libpng's adaptive choice (mostly Paeth for 16-bit depth)
    # for +2% bytes (measured on Hotel renders); any filter and level is lossless.
    params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    ok, png = cv2.imencode(".png", depth_mm.reshape(n * h, w), params)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    text = json.dumps(meta, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return {DEPTH_EXT: png.tobytes(), META_EXT: text.encode("utf-8")}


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
    meta = json.loads(payloads[META_EXT].decode("utf-8"))
    depth = decode_depth_png(payloads[DEPTH_EXT], meta["n_frames"], meta["height_px"], meta["width_px"])
    return Trajectory(meta=meta, depth_mm=depth)
