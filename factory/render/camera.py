"""First-person depth camera maths: projection, view, depth-buffer linearisation, depth encoding.

Conventions (all angles in radians unless the name says ``_deg``):

* World frame: x, y on the ground, z up; a heading of 0 looks along +x, ``pi/2`` along +y.
* The camera is level (optical axis horizontal) at ``eye_height_m`` above the ground.
* Depth is **planar depth**: the distance along the optical axis (the camera-frame z of the
  surface point), which is what depth cameras (Kinect, RealSense) report; it is *not* the
  Euclidean range along the pixel ray. A flat wall facing the camera reads one value.
* Image rows go top to bottom, columns left to right, as returned by ``getCameraImage``.
* Everything at or beyond the far plane (``max_range_m``), or where nothing was drawn, reads
  exactly ``max_range_m``; encoded as uint16 millimetres it reads exactly ``max_range_mm``, so
  the paper's ``p = d / d_max if d < d_max else 1`` is simply ``mm / max_range_mm``.

PyBullet's projection takes the *vertical* field of view, ``vfov = 2 atan(tan(hfov/2) H/W)``.
TinyRenderer samples each pixel at integer raster coordinates of its bottom-up raster (the lower-
left corner of the pixel, not its centre): column ``c`` at NDC ``x = 2c/W - 1`` and row ``r``
(top-down) at NDC ``y = 1 - 2(r + 1)/H``. Measured on pybullet 3.2.7 (an analytic ground model
with half-pixel centres is off by up to 21 cm; with this convention by 0.08 mm), and used by
:meth:`CameraSpec.ground_depth_m` and :meth:`CameraSpec.column_of_bearing`.

This module is pure maths (no PyBullet import); :mod:`factory.render.world` does the rendering.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from common.errors import ConfigError
from common.schemas import to_typed

if TYPE_CHECKING:
    from omegaconf import DictConfig

MM_PER_M: Final = 1000.0  # depth is stored as uint16 millimetres
MAX_RANGE_LIMIT_M: Final = 65.535  # the largest depth uint16 millimetres hold
# TinyRenderer's pixel sampling offsets (see module docstring), in pixels.
_COL_SAMPLE_OFFSET_PX: Final = 0.0
_ROW_SAMPLE_OFFSET_PX: Final = 1.0


@dataclass(frozen=True)
class PixelWindow:
    """A rectangle of image pixels (top-down rows, as returned by ``getCameraImage``).

    Attributes:
        col0, row0: top-left pixel.
        width_px, height_px: size, pixels (> 0).
    """

    col0: int
    row0: int
    width_px: int
    height_px: int

    @property
    def slices(self) -> tuple[slice, slice]:
        """(rows, cols) slices of the window in a full (H, W) image."""
        return slice(self.row0, self.row0 + self.height_px), slice(self.col0, self.col0 + self.width_px)

    @property
    def area_px(self) -> int:
        return self.width_px * self.height_px


def validate_camera(cam: CameraSpec) -> None:
    """Check camera values (a :class:`CameraSpec` or a ``camera`` node); raises ConfigError naming the first bad key."""
    checks = (
        (cam.width_px > 0, "width_px", f"must be > 0, got {cam.width_px}"),
        (cam.height_px > 0, "height_px", f"must be > 0, got {cam.height_px}"),
        (0 < cam.hfov_deg < 180, "hfov_deg", f"must be in (0, 180), got {cam.hfov_deg}"),
        (cam.near_m > 0, "near_m", f"must be > 0, got {cam.near_m}"),
        (cam.max_range_m > cam.near_m, "max_range_m",
         f"must be greater than camera.near_m ({cam.near_m}), got {cam.max_range_m}"),
        (cam.max_range_m <= MAX_RANGE_LIMIT_M, "max_range_m", f"must fit uint16 millimetres (<= {MAX_RANGE_LIMIT_M})"),
        (cam.eye_height_m > 0, "eye_height_m", f"must be > 0, got {cam.eye_height_m}"),
    )
    for ok, key, problem in checks:
        if not ok:
            raise ConfigError(f"camera.{key}", problem)


@dataclass(frozen=True)
class CameraSpec:
    """A level pinhole depth camera carried at eye height.

    Attributes:
        width_px: image width W, pixels.
        height_px: image height H, pixels.
        hfov_deg: horizontal field of view, degrees (paper: 135).
        max_range_m: far plane = saturation depth d_max, metres (paper: 7).
        near_m: near clipping plane, metres (> 0: PyBullet depth with near = 0 is all NaN).
        eye_height_m: height of the optical centre above the ground, metres.
    """

    width_px: int = 320
    height_px: int = 240
    hfov_deg: float = 135.0
    max_range_m: float = 7.0
    near_m: float = 0.05
    eye_height_m: float = 1.6

    def __post_init__(self) -> None:
        validate_camera(self)

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping[str, Any]) -> CameraSpec:
        """The ``camera`` node of a composed config (or a mapping of these fields) as a spec.

        Raises:
            ConfigError: a value is out of range (names the ``camera.*`` key).
        """
        return to_typed(cls, cfg, "camera")

    def in_view(
        self, forward_m: float | np.ndarray, left_m: float | np.ndarray, radius_m: float
    ) -> bool | np.ndarray:
        """Whether circles meet the horizontal view frustum (near/far planes and the side planes).

        A circle of radius ``r`` at camera coordinates (``forward``, ``left``) is out of view if its
        planar depth is beyond ``max_range_m + r`` or below ``near_m - r``, or it lies more than
        ``r`` outside either side plane of the horizontal field of view. Conservative: a circle
        reported in view may still cover no pixel.

        Args:
            forward_m: centres' distance along the optical axis, metres: a float or (N,) array.
            left_m: centres' distance to the left of it, metres, same shape.
            radius_m: circle radius, metres.

        Returns:
            bool, or (N,) bool array for array input.
        """
        half = math.radians(self.hfov_deg) / 2.0
        behind_side = -forward_m * math.sin(half)
        side = left_m * math.cos(half)
        return (
            (forward_m - radius_m < self.max_range_m)
            & (forward_m + radius_m > self.near_m)
            & (behind_side + side <= radius_m)
            & (behind_side - side <= radius_m)
        )

    @property
    def aspect(self) -> float:
        """Width / height."""
        return self.width_px / self.height_px

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view, degrees: ``2 atan(tan(hfov/2) * H / W)``."""
        half_h = math.radians(self.hfov_deg) / 2.0
        return math.degrees(2.0 * math.atan(math.tan(half_h) / self.aspect))

    @property
    def max_range_mm(self) -> int:
        """Saturation depth in whole millimetres (the uint16 value of 'nothing in range')."""
        return int(round(self.max_range_m * MM_PER_M))

    def projection_matrix(self) -> tuple[float, ...]:
        """OpenGL perspective matrix, column-major 16-tuple (as ``computeProjectionMatrixFOV``)."""
        f = 1.0 / math.tan(math.radians(self.vfov_deg) / 2.0)
        n, far = self.near_m, self.max_range_m
        return (
            f / self.aspect, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            0.0, 0.0, (far + n) / (n - far), -1.0,
            0.0, 0.0, 2.0 * far * n / (n - far), 0.0,
        )  # fmt: skip

    @property
    def full_window(self) -> PixelWindow:
        """The whole image as a :class:`PixelWindow`."""
        return PixelWindow(0, 0, self.width_px, self.height_px)

    def window_projection_matrix(self, window: PixelWindow) -> tuple[float, ...]:
        """Off-centre projection that renders only ``window``, sampling the full image's pixels.

        Rendering ``window.width_px x window.height_px`` pixels with this matrix gives the
        window's pixels of the full render (same rays: clip-space x and y are remapped by an
        affine map, so TinyRenderer's integer sample points land on the same rays). Measured
        on pybullet 3.2.7: the z-buffer differs by at most 2 float32 ulp (< 0.2 mm of depth at
        7 m), coverage is the same.
        """
        full = self.projection_matrix()
        w_full, h_full = self.width_px, self.height_px
        w, h = window.width_px, window.height_px
        bottom = h_full - window.row0 - h  # first row of the window counted bottom-up
        sx, ox = w_full / w, (w_full - 2 * window.col0 - w) / w
        sy, oy = h_full / h, (h_full - 2 * bottom - h) / h
        matrix = list(full)
        # Row 3 of the projection is (0, 0, -1, 0): new row 0 = sx row0 + ox row3, same for row 1.
        matrix[0], matrix[8] = sx * full[0], sx * full[8] + ox * full[11]
        matrix[5], matrix[9] = sy * full[5], sy * full[9] + oy * full[11]
        return tuple(matrix)

    def window_of_boxes(
        self,
        forward_m: tuple[np.ndarray, np.ndarray],
        left_m: tuple[np.ndarray, np.ndarray],
        up_m: tuple[float, float],
        margin_px: int = 1,
    ) -> PixelWindow | None:
        """Smallest pixel window holding every pixel that camera-aligned boxes can cover.

        Box ``i`` spans ``forward_m[0][i]..forward_m[1][i]`` along the optical axis,
        ``left_m[0][i]..left_m[1][i]`` to its left and heights ``up_m`` (world z, metres); the
        part nearer than ``near_m`` is clipped, as the renderer does. Boxes wholly nearer than
        ``near_m`` are ignored.

        Args:
            forward_m: (lo, hi) arrays (N,), metres.
            left_m: (lo, hi) arrays (N,), metres.
            up_m: (z_lo, z_hi), world metres.
            margin_px: extra pixels on each side (the renderer's float32 vertex rounding).

        Returns:
            The window, or None if no pixel can be covered.
        """
        f_lo = np.maximum(np.asarray(forward_m[0], dtype=np.float64), self.near_m)
        f_hi = np.asarray(forward_m[1], dtype=np.float64)
        keep = f_hi >= self.near_m
        if not keep.any():
            return None
        f = np.stack([f_lo[keep], f_hi[keep]])[:, None, :]  # (2, 1, N)
        side = np.stack([np.asarray(left_m[0])[keep], np.asarray(left_m[1])[keep]])[None, :, :]
        heights = (np.array(up_m, dtype=np.float64) - self.eye_height_m)[None, :, None]
        tan_h = math.tan(math.radians(self.hfov_deg) / 2.0)
        tan_v = math.tan(math.radians(self.vfov_deg) / 2.0)
        u = (1.0 - side / (f * tan_h)) * self.width_px / 2.0 - _COL_SAMPLE_OFFSET_PX  # column
        v = (1.0 + heights / (f * tan_v)) * self.height_px / 2.0  # bottom-up row of the sample
        c_lo = max(0, math.ceil(float(u.min())) - margin_px)
        c_hi = min(self.width_px - 1, math.floor(float(u.max())) + margin_px)
        b_lo = max(0, math.ceil(float(v.min())) - margin_px)
        b_hi = min(self.height_px - 1, math.floor(float(v.max())) + margin_px)
        if c_lo > c_hi or b_lo > b_hi:
            return None
        top = self.height_px - 1 - b_hi  # bottom-up sample i is top-down row H - 1 - i
        return PixelWindow(c_lo, top, c_hi - c_lo + 1, b_hi - b_lo + 1)

    def view_matrix(self, x_m: float, y_m: float, heading_rad: float) -> tuple[float, ...]:
        """Level look-at matrix, column-major 16-tuple (as ``computeViewMatrix``).

        Args:
            x_m, y_m: camera position on the ground, metres (the eye is ``eye_height_m`` above).
            heading_rad: viewing direction, counter-clockwise from +x.
        """
        c, s, z = math.cos(heading_rad), math.sin(heading_rad), self.eye_height_m
        # Rows: right = (s, -c, 0), up = (0, 0, 1), back = (-c, -s, 0); translation = -R @ eye.
        return (
            s, 0.0, -c, 0.0,
            -c, 0.0, -s, 0.0,
            0.0, 1.0, 0.0, 0.0,
            -(s * x_m - c * y_m), -z, c * x_m + s * y_m, 1.0,
        )  # fmt: skip

    def column_of_bearing(self, bearing_rad: float) -> float:
        """Image column (fractional, TinyRenderer sampling) where a vertical line at a bearing falls.

        Args:
            bearing_rad: angle from the optical axis, positive to the left (counter-clockwise).
        """
        tan_half = math.tan(math.radians(self.hfov_deg) / 2.0)
        ndc_x = -math.tan(bearing_rad) / tan_half
        return (ndc_x + 1.0) * self.width_px / 2.0 - _COL_SAMPLE_OFFSET_PX

    @cached_property
    def _column_left_slopes(self) -> np.ndarray:
        tan_half_h = math.tan(math.radians(self.hfov_deg) / 2.0)
        cols = np.arange(self.width_px, dtype=np.float64)
        ndc_x = 2.0 * (cols + _COL_SAMPLE_OFFSET_PX) / self.width_px - 1.0
        slopes = -ndc_x * tan_half_h
        slopes.setflags(write=False)
        return slopes

    def column_left_slopes(self) -> np.ndarray:
        """Horizontal direction of each column's sample ray: metres to the left per metre forward.

        The ray of column ``c`` (TinyRenderer sampling) is ``forward + slope[c] * left`` in the
        ground plane; a point at planar depth ``d`` on it is ``d * slope[c]`` metres left of the axis.

        Returns:
            (W,) float64, read-only; positive on the left half of the image.
        """
        return self._column_left_slopes

    @cached_property
    def _row_up_slopes(self) -> np.ndarray:
        tan_half_v = math.tan(math.radians(self.vfov_deg) / 2.0)
        rows = np.arange(self.height_px, dtype=np.float64)
        ndc_y = 1.0 - 2.0 * (rows + _ROW_SAMPLE_OFFSET_PX) / self.height_px
        slopes = ndc_y * tan_half_v
        slopes.setflags(write=False)
        return slopes

    def row_up_slopes(self) -> np.ndarray:
        """Vertical direction of each row's sample ray: metres up per metre of planar depth.

        A point at planar depth ``d`` seen on image row ``r`` (top-down, TinyRenderer sampling)
        is at height ``eye_height_m + d * slope[r]``.

        Returns:
            (H,) float64, read-only; decreasing, > 0 above the horizon, exactly 0 on the level row
            when H is even.
        """
        return self._row_up_slopes

    @cached_property
    def _ground_depth_m(self) -> np.ndarray:
        tan_down = -self.row_up_slopes()  # > 0 below the horizon
        depth = np.full(self.height_px, self.max_range_m)
        below = tan_down > 0
        depth[below] = np.minimum(self.eye_height_m / tan_down[below], self.max_range_m)
        image = np.repeat(depth.astype(np.float32)[:, None], self.width_px, axis=1)
        image.setflags(write=False)
        return image

    def ground_depth_m(self) -> np.ndarray:
        """Planar depth of an infinite flat ground (z = 0) seen by this level camera.

        A ground point on pixel row r has camera height offset ``-eye_height_m``, so its planar
        depth is ``eye_height_m / tan(angle below the axis)``: one constant per row.

        Returns:
            (H, W) float32 metres, read-only; ``max_range_m`` at and above the horizon or where
            the ground is farther than the far plane.
        """
        return self._ground_depth_m

    def zbuffer_to_depth_m(self, zbuffer: np.ndarray, window: PixelWindow | None = None) -> np.ndarray:
        """Linearise PyBullet's non-linear depth buffer to planar metric depth.

        ``d = far * near / (far - (far - near) * z)``; float32 precision of the buffer limits
        the result to ~0.06 mm at 7 m (near 0.05 m).

        Args:
            zbuffer: (H, W) or (H*W,) float, values in [0, 1] from ``getCameraImage``.
            window: the pixel window rendered (see :meth:`window_projection_matrix`); None =
                the full image.

        Returns:
            (H, W) float32 planar depth, metres, in [near_m, max_range_m]; exactly
            ``max_range_m`` where nothing nearer than the far plane was drawn. With a window,
            its (height_px, width_px) instead.
        """
        shape = (self.height_px, self.width_px) if window is None else (window.height_px, window.width_px)
        z = np.asarray(zbuffer, dtype=np.float32).reshape(shape)
        n, far = self.near_m, self.max_range_m
        a = np.float32(far * n / (far - n))
        b = np.float32(far / (far - n))
        with np.errstate(divide="ignore"):
            depth = a / (b - z)
        np.minimum(depth, np.float32(far), out=depth)
        depth[z >= 1.0] = np.float32(far)
        return depth


def depth_to_mm(depth_m: np.ndarray, max_range_m: float) -> np.ndarray:
    """Encode metric depth as rounded uint16 millimetres, saturated at the far plane.

    Args:
        depth_m: (H, W) float, metres.
        max_range_m: saturation depth d_max, metres (<= 65.535).

    Returns:
        (H, W) uint16 millimetres in [0, round(max_range_m * 1000)].
    """
    max_mm = round(max_range_m * MM_PER_M)
    mm = np.multiply(depth_m, MM_PER_M, dtype=np.float64)  # exact for float32 input: no double rounding
    np.rint(mm, out=mm)
    np.clip(mm, 0, max_mm, out=mm)
    return mm.astype(np.uint16)
