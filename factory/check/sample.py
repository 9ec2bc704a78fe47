"""The content rules of one sample: the schema of :mod:`factory.dataset.samples`, checked.

:func:`check_sample` takes one sample's payloads and returns its problems as one-line messages:
``meta.json`` is parsed with ``json.loads`` only (nothing is unpickled or evaluated) and checked
field by field against :class:`~factory.dataset.samples.SampleMeta` (its fields, their types and
per-frame dtypes; the value rules are here: lengths, finite numbers — ``json.loads`` accepts NaN and Infinity, so
they are looked for —, valid and consistent scene/source/split/outcome, contiguous frames with
``t_s == frame / rate_hz``); the depth member of the sample's schema (``depth.png16``, or a schema-1
``depth.png``) is checked chunk by chunk (CRCs, a 16-bit greyscale header of shape
``(n_frames * height_px, width_px)``, and for schema 2 a ``socnav-depth`` chunk that agrees with the
meta) before it is decoded once with ``cv2.imdecode``, then range-checked (``depth_mm <= max_range_m *
1000``, i.e. ``p <= 1``) and compared with ``min_depth_m``. The motion must be one a pedestrian can
make: the stored velocities are the factory's ``np.gradient`` of the stored positions over
``1 / rate_hz`` (to ``VELOCITY_TOL_MPS``), and no speed exceeds ``MAX_SPEED_MPS``. Thread-safe:
:mod:`factory.check` runs it in a pool.
"""

from __future__ import annotations

import json
import logging
import math
import re
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import cv2
import numpy as np

from factory.check.report import short_repr
from factory.dataset.samples import (
    DEPTH_EXTS,
    DEPTH_TEXT_KEYWORD,
    LABEL_FIELDS,
    META_EXT,
    OUTCOMES,
    PER_FRAME_DTYPES,
    PER_FRAME_FIELDS,
    SCALAR_FIELDS,
    SCALAR_TYPES,
    SOURCES,
    SPLITS,
    depth_text,
    sample_key,
)
from factory.render.camera import MAX_RANGE_LIMIT_M

log = logging.getLogger(__name__)

_ALL_OUTCOMES: Final = tuple(o for per_source in OUTCOMES.values() for o in per_source)
TIME_TOL_S: Final = 1e-6  # t_s is written as frame / rate_hz; JSON round-trips float64 exactly
MIN_DEPTH_TOL_MM: Final = 0.5 + 1e-6  # min_depth_m may be unrounded; the image is rounded to 1 mm
# Velocities are np.gradient of the positions in float64, which JSON round-trips exactly: any
# difference beyond float rounding is a writer that stored something else.
VELOCITY_TOL_MPS: Final = 1e-6
# Faster than any pedestrian: world-class sprinters peak near 12.4 m/s (the factory drops raw tracks
# faster than scene.plausibility.max_speed_mps, 7 m/s, before resampling).
MAX_SPEED_MPS: Final = 12.0
_PNG_SIGNATURE: Final = b"\x89PNG\r\n\x1a\n"
_NAME_RE: Final = re.compile(r"[A-Za-z0-9_]+")  # scene names: no '.', '-', '/' (keys, shard names)

_INT, _NUM, _STR = "an integer", "a finite number", "a string"
_KINDS: Final = {int: _INT, float: _NUM, str: _STR}  # SampleMeta's scalar field types
# The rule of each scalar field of SampleMeta (goal_m, a pair, is checked on its own).
_RULES: Final[dict[str, tuple[Callable[[Any], bool], str]]] = {
    "schema": (lambda v: v in DEPTH_EXTS, " | ".join(map(str, DEPTH_EXTS))),
    "ped_id": (lambda v: v >= 0, ">= 0"),
    "group_id": (lambda v: v >= -1, ">= -1"),
    "n_frames": (lambda v: v >= 1, ">= 1"),
    "width_px": (lambda v: v >= 1, ">= 1"),
    "height_px": (lambda v: v >= 1, ">= 1"),
    "rate_hz": (lambda v: v > 0, "> 0"),
    "hfov_deg": (lambda v: 0 < v < 180, "in (0, 180)"),
    "max_range_m": (lambda v: 0 < v <= MAX_RANGE_LIMIT_M, f"in (0, {MAX_RANGE_LIMIT_M}]"),
    "eye_height_m": (lambda v: v > 0, "> 0"),
    "scene": (lambda v: _NAME_RE.fullmatch(v) is not None, "letters, digits and '_'"),
    "source": (lambda v: v in SOURCES, " | ".join(SOURCES)),
    "split": (lambda v: v in SPLITS, " | ".join(SPLITS)),
    "outcome": (lambda v: v in _ALL_OUTCOMES, " | ".join(_ALL_OUTCOMES)),
}
_SCALARS: Final = {name: (_KINDS[SCALAR_TYPES[name]], *rule) for name, rule in _RULES.items()}
_MAX_EXACT_INT: Final = 2**53  # larger JSON integers do not convert to float64 exactly (or at all)
_INT_TYPES: Final = frozenset({int})  # json.loads gives int, float, str, bool, None, list, dict
_REAL_TYPES: Final = frozenset({int, float})  # NaN/Infinity are floats: caught afterwards, with their index
_SHAPE_FIELDS: Final = ("n_frames", "width_px", "height_px", "max_range_m", "scene", "source", "ped_id")


def is_int(v: Any) -> bool:
    """A JSON integer (``bool`` is an int subclass: rejected)."""
    return type(v) is int


def is_num(v: Any) -> bool:
    """A finite JSON number that converts to float64 (int or float, not bool)."""
    if type(v) is int:
        return abs(v) <= _MAX_EXACT_INT
    return type(v) is float and math.isfinite(v)


@dataclass(frozen=True)
class Expectation:
    """What every sample of one shard must say (from the shard's manifest entry and the config).

    Attributes:
        scene, source, split: the shard entry's values.
        config: camera values and ``rate_hz`` recorded in the manifest's config, when present.
    """

    scene: str | None
    source: str | None
    split: str | None
    config: dict[str, float]


def _scalar_problems(meta: dict[str, Any], expect: Expectation, bad: set[str]) -> list[str]:
    out = []
    for name, (kind, valid, rule) in _SCALARS.items():
        if name not in meta:
            bad.add(name)
            continue
        value = meta[name]
        type_ok = is_int(value) if kind == _INT else is_num(value) if kind == _NUM else type(value) is str
        if not type_ok or not valid(value):
            bad.add(name)
            out.append(f"meta.json {name} = {short_repr(value)}: must be {kind}, {rule}")
    for name in ("scene", "source", "split"):
        if name not in bad and getattr(expect, name) is not None and meta[name] != getattr(expect, name):
            out.append(f"meta.json {name} = {short_repr(meta[name])} but the shard is {getattr(expect, name)!r}")
    if not {"source", "outcome"} & bad and meta["outcome"] not in OUTCOMES[meta["source"]]:
        out.append(f"meta.json outcome {meta['outcome']!r} is not valid for a {meta['source']} trajectory")
    for name, wanted in expect.config.items():
        if name not in bad and not math.isclose(meta[name], wanted, rel_tol=1e-9):
            out.append(f"meta.json {name} = {meta[name]!r} but the manifest config says {wanted!r}")
    goal = meta.get("goal_m")
    if "goal_m" in meta and not (type(goal) is list and len(goal) == 2 and all(map(is_num, goal))):
        out.append(f"meta.json goal_m = {short_repr(goal)}: must be [x, y], finite numbers")
    return out


def _per_frame_arrays(meta: dict[str, Any], n_frames: int, out: list[str]) -> dict[str, np.ndarray]:
    """Valid per-frame fields as float64 (``frame`` as int64) arrays; problems appended to ``out``."""
    arrays = {}
    for name in (*PER_FRAME_FIELDS, *LABEL_FIELDS):
        if name not in meta:
            continue
        values = meta[name]
        if type(values) is not list or len(values) != n_frames:
            length = f"{len(values)} entries" if type(values) is list else type(values).__name__
            out.append(f"meta.json {name} must be a list of n_frames = {n_frames} values, got {length}")
            continue
        integer = np.issubdtype(PER_FRAME_DTYPES[name], np.integer)
        allowed = _INT_TYPES if integer else _REAL_TYPES
        if not set(map(type, values)) <= allowed:  # one C-level pass; the index only on failure
            wrong = next(i for i, v in enumerate(values) if type(v) not in allowed)
            kind = "an integer" if integer else "a number"
            out.append(f"meta.json {name}[{wrong}] = {short_repr(values[wrong])} is not {kind}")
            continue
        try:
            array = np.asarray(values, dtype=PER_FRAME_DTYPES[name])
        except OverflowError:
            out.append(f"meta.json {name} holds an integer too large to convert")
            continue
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            out.append(f"meta.json {name}[{bad[0]}] is {array[bad[0]]} (not a finite number; {bad.size} such)")
            continue
        arrays[name] = array
    return arrays


def _timeline_problems(arrays: dict[str, np.ndarray], rate_hz: float | None) -> list[str]:
    if "frame" not in arrays:
        return []
    frames, out = arrays["frame"], []
    steps = np.diff(frames)
    bad = np.flatnonzero(steps != 1)
    if bad.size:
        i = int(bad[0])
        what = "repeats" if steps[i] == 0 else "does not follow"
        out.append(f"meta.json frame[{i + 1}] = {frames[i + 1]} {what} frame[{i}] = {frames[i]} "
                   f"(frames must be consecutive; {bad.size} break(s))")
    if rate_hz is not None and "t_s" in arrays:
        error = np.abs(arrays["t_s"] - frames / rate_hz)
        i = int(np.argmax(error))
        if error[i] > TIME_TOL_S:
            out.append(f"meta.json t_s[{i}] = {arrays['t_s'][i]} but frame / rate_hz = {frames[i] / rate_hz}")
    return out


@dataclass
class MetaCheck:
    """Outcome of :func:`check_meta`.

    Attributes:
        meta: the parsed object (None if ``meta.json`` is not a JSON object).
        bad: scalar fields that are missing or invalid.
        arrays: valid per-frame fields, float64 (``frame`` int64), each (n_frames,).
        problems: messages.
    """

    meta: dict[str, Any] | None
    bad: set[str] = field(default_factory=set)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int | None:
        return self.meta["n_frames"] if self.meta is not None and "n_frames" not in self.bad else None

    @property
    def usable(self) -> bool:
        """Shape and identity fields valid: the depth image and the key can be checked."""
        return self.meta is not None and not self.bad & set(_SHAPE_FIELDS)


def check_meta(data: bytes, expect: Expectation) -> MetaCheck:
    """Parse (``json.loads`` only) and check one ``meta.json`` against the schema."""
    try:
        meta = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as exc:
        return MetaCheck(None, problems=[f"meta.json is not valid UTF-8 JSON ({exc})"])
    if not isinstance(meta, dict):
        return MetaCheck(None, problems=[f"meta.json is a JSON {type(meta).__name__}, not an object"])
    result = MetaCheck(meta)
    out = result.problems
    missing = [name for name in (*SCALAR_FIELDS, *PER_FRAME_FIELDS) if name not in meta]
    extra = sorted(set(meta) - set(SCALAR_FIELDS) - set(PER_FRAME_FIELDS) - set(LABEL_FIELDS))
    labels = [name for name in LABEL_FIELDS if name in meta]
    if missing:
        out.append(f"meta.json lacks field(s) {', '.join(missing)}")
    if labels and len(labels) != len(LABEL_FIELDS):
        out.append(f"meta.json has {labels[0]} without {', '.join(n for n in LABEL_FIELDS if n not in meta)} "
                   "(the labels come in pairs)")
    if extra:
        out.append(f"meta.json has undocumented field(s) {', '.join(extra)}")
    out += _scalar_problems(meta, expect, result.bad)
    if result.n_frames is not None:
        result.arrays = _per_frame_arrays(meta, result.n_frames, out)
    rate_hz = None if "rate_hz" in result.bad else meta["rate_hz"]
    out += _timeline_problems(result.arrays, rate_hz)
    out += _motion_problems(result.arrays, rate_hz)
    return result


def _motion_problems(arrays: dict[str, np.ndarray], rate_hz: float | None) -> list[str]:
    """Velocities that are not the positions' ``np.gradient``, and speeds no pedestrian reaches."""
    if rate_hz is None or not {"x_m", "y_m", "vx_mps", "vy_mps"} <= arrays.keys() or len(arrays["x_m"]) < 2:
        return []
    out = []
    for position, velocity in (("x_m", "vx_mps"), ("y_m", "vy_mps")):
        expected = np.gradient(arrays[position], 1.0 / rate_hz)
        error = np.abs(arrays[velocity] - expected)
        bad = np.flatnonzero(error > VELOCITY_TOL_MPS)
        if bad.size:
            i = int(bad[0])
            out.append(f"meta.json {velocity}[{i}] = {arrays[velocity][i]:.6g} m/s but the positions give "
                       f"{expected[i]:.6g} m/s (np.gradient of {position} over 1 / rate_hz; {bad.size} such)")
    for vx, vy, what in (("vx_mps", "vy_mps", "speed"), (*LABEL_FIELDS, "labelled speed")):
        if not {vx, vy} <= arrays.keys():
            continue
        speeds = np.hypot(arrays[vx], arrays[vy])
        fast = np.flatnonzero(speeds > MAX_SPEED_MPS)
        if fast.size:
            i = int(fast[0])
            out.append(f"meta.json {what} at frame index {i} is {speeds[i]:.3g} m/s, faster than a pedestrian "
                       f"({MAX_SPEED_MPS:g} m/s; {fast.size} such frames)")
    return out


def png_structure_problem(data: bytes, shape: tuple[int, int], name: str = DEPTH_EXTS[2]) -> str | None:
    """Check a PNG's chunks (CRCs, IHDR first, IEND last) and that it is 16-bit grey of ``shape``.

    Done before decoding, so corrupt bytes get a precise message and a huge image is never inflated.
    ``name``: the member's extension, for the messages.
    """
    if not data.startswith(_PNG_SIGNATURE):
        return f"{name} is not a PNG (bad signature)"
    view, pos = memoryview(data), len(_PNG_SIGNATURE)
    while pos + 12 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 12 + length
        label = kind.decode("latin-1")
        if end > len(data):
            return f"{name} is truncated inside chunk {label} at byte {pos}"
        if zlib.crc32(view[pos + 4 : end - 4]) != struct.unpack_from(">I", data, end - 4)[0]:
            return f"{name} chunk {label} at byte {pos} fails its CRC check (corrupt bytes)"
        if pos == len(_PNG_SIGNATURE):
            if kind != b"IHDR" or length != 13:
                return f"{name} does not start with an IHDR chunk"
            width, height, bits, colour = struct.unpack_from(">IIBB", data, pos + 8)
            if (bits, colour) != (16, 0):
                return f"{name} is {bits}-bit colour type {colour}, expected 16-bit greyscale (type 0)"
            if (height, width) != shape:
                return f"{name} has shape {(height, width)}, expected {shape} (n_frames * height_px, width_px)"
        if kind == b"IEND":
            return None if end == len(data) else f"{name} has {len(data) - end} bytes after its IEND chunk"
        pos = end
    return f"{name} is truncated (no IEND chunk)"


def depth_text_problem(data: bytes, meta: dict[str, Any]) -> str | None:
    """A schema-2 depth member's ``socnav-depth`` chunk must be there and agree with its ``meta.json``."""
    keyword = DEPTH_TEXT_KEYWORD.decode()
    try:
        text = depth_text(data)
    except (ValueError, RecursionError) as exc:
        return f"{DEPTH_EXTS[2]} chunk {keyword} is not a JSON object ({exc})"
    if text is None:
        return f"{DEPTH_EXTS[2]} has no {keyword} chunk (its frame count and range)"
    wanted = {"max_range_m": meta["max_range_m"], "n_frames": meta["n_frames"]}
    if text != wanted:
        return f"{DEPTH_EXTS[2]} chunk {keyword} says {short_repr(text, 80)}, its meta.json {wanted}"
    return None


def check_depth(data: bytes, meta: dict[str, Any], min_depth_m: np.ndarray | None) -> list[str]:
    """Decode the depth member of ``meta``'s schema once and check its shape, chunk, range and per-frame
    minima against the meta."""
    n, height, width, name = meta["n_frames"], meta["height_px"], meta["width_px"], DEPTH_EXTS[meta["schema"]]
    problem = png_structure_problem(data, (n * height, width), name)
    if problem is None and meta["schema"] >= 2:
        problem = depth_text_problem(data, meta)
    if problem:
        return [problem]
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        image = None
        log.debug("cv2.imdecode: %s", exc)
    if image is None or image.dtype != np.uint16 or image.shape != (n * height, width):
        return [f"{name} does not decode to a uint16 image of its header's shape (corrupt image data)"]
    out = []
    max_mm = round(meta["max_range_m"] * 1000.0)
    peak = int(image.max())
    if peak > max_mm:
        count = int(np.count_nonzero(image > max_mm))
        out.append(f"{name} has {count} pixels beyond max_range_m = {meta['max_range_m']} m "
                   f"(largest {peak} mm, p = {peak / max_mm:.4f} > 1)")
    if min_depth_m is not None:
        minima_mm = image.reshape(n, -1).min(axis=1)
        bad = np.flatnonzero(np.abs(min_depth_m * 1000.0 - minima_mm) > MIN_DEPTH_TOL_MM)
        if bad.size:
            i = int(bad[0])
            out.append(f"meta.json min_depth_m disagrees with {name} in {bad.size} frame(s) (first: "
                       f"frame index {i}, meta {min_depth_m[i]} m, image {minima_mm[i] / 1000.0} m)")
    return out


def check_sample(key: str, payloads: dict[str, bytes], expect: Expectation) -> tuple[int | None, list[str]]:
    """Check one sample's members.

    Args:
        key: the sample key (tar member names without extension).
        payloads: {extension: bytes} of its documented members (either schema's).
        expect: what the shard's samples must say.

    Returns:
        (its ``n_frames`` if ``meta.json`` gives a valid one, else None; problem messages).
    """
    if META_EXT not in payloads:
        depth = [] if set(payloads) & set(DEPTH_EXTS.values()) else [f"missing member {key}.{DEPTH_EXTS[2]}"]
        return None, [*depth, f"missing member {key}.{META_EXT}"]
    meta = check_meta(payloads[META_EXT], expect)
    out = list(meta.problems)
    if meta.meta is None or "schema" in meta.bad:
        return meta.n_frames, out
    ext = DEPTH_EXTS[meta.meta["schema"]]
    out += [f"member {key}.{other} does not belong to a schema-{meta.meta['schema']} sample (its depth is {ext})"
            for other in DEPTH_EXTS.values() if other != ext and other in payloads]
    if ext not in payloads:
        out.insert(0, f"missing member {key}.{ext}")
    if meta.usable:
        expected_key = sample_key(meta.meta["scene"], meta.meta["source"], meta.meta["ped_id"])
        if key != expected_key:
            out.append(f"key does not match its meta.json (expected {expected_key!r})")
        if ext in payloads:
            out += check_depth(payloads[ext], meta.meta, meta.arrays.get("min_depth_m"))
    return meta.n_frames, out
