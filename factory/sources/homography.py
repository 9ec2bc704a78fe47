"""Image-pixel <-> world-metre homographies (applied once, at the dataset border), and their handedness.

Datasets ship a 3x3 matrix ``H`` mapping homogeneous coordinates of their images to world metres.
Two things differ between datasets, and every scene states both:

- ``homography_input``: which coordinates ``H`` takes. ``"image"``: image pixels, origin at the
  top-left pixel centre, column to the right, row *down* (BIWI, and zara01's ``H.txt``).
  ``"centred_y_up"``: the UCY ``.vsp`` files' own coordinates, origin at the image centre, x to the
  right, y *up*, ``(x, y) = (col - W/2, H/2 - row)`` with ``[W, H] = source.image_size_px`` (some
  published UCY homographies are of this kind).
- ``pixel_order``: which of the two comes first. ``"col_row"`` means ``H @ [u, v, 1]`` with ``u``
  the column (or x) and ``v`` the row (or y); ``"row_col"`` means ``H @ [v, u, 1]``.

A :class:`Homography` always *takes image pixels* ``(column, row)``; it converts them to what its
``H`` expects. So every caller (the obstacle map, the track readers, the preview) speaks image
pixels, and only the scene config says what ``H.txt`` itself wants.

**Handedness.** A camera looking down at the ground sees the world unmirrored. Written in
``(col, row)`` with the row growing down (a left-handed pair seen from above), the pixel -> world
map must therefore have a *negative* Jacobian determinant everywhere on the image
(:func:`handedness`); a positive one is a mirror image of the place, which swaps the side people
pass each other on. For a homography the determinant is ``det(M) / w**3`` (``M`` the matrix in
``(col, row)``, ``w`` the third homogeneous coordinate), so its sign is constant over the image
unless the horizon (``w = 0``) crosses it; checking the four image corners is exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import numpy as np

from common.errors import InputFileError

PixelOrder = Literal["col_row", "row_col"]
HomographyInput = Literal["image", "centred_y_up"]
PIXEL_ORDERS: Final = ("col_row", "row_col")
HOMOGRAPHY_INPUTS: Final = ("image", "centred_y_up")
# Below this |det| (relative to the matrix scale) a homography cannot be inverted reliably.
_SINGULAR_RCOND: Final = 1e-12


@dataclass(frozen=True)
class Homography:
    """A pixel -> world homography.

    Attributes:
        matrix: (3, 3) float64, maps ``[a, b, 1]`` (the coordinates ``input`` names) to world metres.
        pixel_order: which coordinate is ``a`` (see module docstring).
        source: file it was read from (for error messages).
        input: which coordinates ``matrix`` takes: ``"image"`` pixels or ``"centred_y_up"``.
        image_size_px: ``(width, height)`` of the image, needed for ``"centred_y_up"``.
    """

    matrix: np.ndarray
    pixel_order: PixelOrder  # scene.pixel_order
    source: str = "<memory>"
    input: HomographyInput = "image"  # scene.homography_input
    image_size_px: tuple[float, float] | None = None  # scene.source.image_size_px

    def __post_init__(self) -> None:
        if self.input == "centred_y_up" and self.image_size_px is None:
            raise ValueError("a centred_y_up homography needs image_size_px")

    def to_input(self, cols_rows: np.ndarray) -> np.ndarray:
        """Image ``(column, row)`` -> the ``[a, b]`` that ``matrix`` takes. (N, 2) -> (N, 2) float64."""
        pts = np.asarray(cols_rows, dtype=np.float64).reshape(-1, 2)
        if self.input == "centred_y_up":
            width, height = self.image_size_px
            pts = np.column_stack([pts[:, 0] - width / 2, height / 2 - pts[:, 1]])
        return pts[:, ::-1] if self.pixel_order == "row_col" else pts

    def from_input(self, ab: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_input`: ``[a, b]`` -> image ``(column, row)``."""
        pts = np.asarray(ab, dtype=np.float64).reshape(-1, 2)
        if self.pixel_order == "row_col":
            pts = pts[:, ::-1]
        if self.input == "centred_y_up":
            width, height = self.image_size_px
            pts = np.column_stack([pts[:, 0] + width / 2, height / 2 - pts[:, 1]])
        return pts

    def pixels_to_world(self, cols_rows: np.ndarray) -> np.ndarray:
        """Map image pixels to world metres.

        Args:
            cols_rows: (N, 2) float, image ``(column, row)`` coordinates (top-left origin, row down).

        Returns:
            (N, 2) float64 world ``(x, y)`` in metres.
        """
        return _apply(self.matrix, self.to_input(cols_rows))

    def world_to_pixels(self, xy_m: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`pixels_to_world`: (N, 2) metres -> (N, 2) ``(column, row)``."""
        return self.from_input(_apply(np.linalg.inv(self.matrix), np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)))

    def col_row_matrix(self) -> np.ndarray:
        """(3, 3) float64 ``M`` with ``world ~ M @ [col, row, 1]`` (the input conversion folded in)."""
        corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        ab = self.to_input(corners)  # the conversion is affine: three points fix it
        to_input = np.vstack([np.column_stack([ab[1] - ab[0], ab[2] - ab[0], ab[0]]), [0.0, 0.0, 1.0]])
        return self.matrix @ to_input

    def describe(self) -> str:
        """``H.txt (homography_input=image, pixel_order=col_row)``, for messages."""
        return f"{self.source} (homography_input={self.input}, pixel_order={self.pixel_order})"


def _apply(matrix: np.ndarray, pts: np.ndarray) -> np.ndarray:
    homog = np.hstack([pts, np.ones((len(pts), 1))]) @ matrix.T
    return homog[:, :2] / homog[:, 2:3]


@dataclass(frozen=True)
class Handedness:
    """The sign of the pixel -> world Jacobian over an image (see the module docstring).

    Attributes:
        det_range: (lowest, highest) Jacobian determinant at the image corners, m^2 per px^2.
        horizon_inside: the horizon (``w = 0``) crosses the image: the sign changes on it.
    """

    det_range: tuple[float, float]
    horizon_inside: bool

    @property
    def mirrored(self) -> bool:
        """True where the world comes out as a mirror image (positive determinant)."""
        return not self.horizon_inside and self.det_range[0] > 0


def handedness(homography: Homography, box_px: tuple[float, float, float, float]) -> Handedness:
    """Jacobian determinant of the pixel -> world map over an image region.

    ``det J = det(M) / w**3`` with ``M`` the ``(col, row)`` matrix; ``w`` is affine in the pixel, so
    its sign at the region's corners is its sign everywhere inside.

    Args:
        homography: the scene's homography.
        box_px: ``(col_min, row_min, col_max, row_max)`` of the region, image pixels (a whole
            ``W x H`` image: :func:`image_box_px`).
    """
    c0, r0, c1, r1 = (float(v) for v in box_px)
    matrix = homography.col_row_matrix()
    corners = np.array([[c0, r0, 1.0], [c1, r0, 1.0], [c0, r1, 1.0], [c1, r1, 1.0]])
    w = corners @ matrix[2]
    dets = np.linalg.det(matrix) / w**3
    return Handedness(det_range=(float(dets.min()), float(dets.max())), horizon_inside=bool(w.min() * w.max() <= 0))


def image_box_px(width_px: float, height_px: float) -> tuple[float, float, float, float]:
    """The region a ``width x height`` image covers: its pixels' outer edges (centres on integers)."""
    return -0.5, -0.5, float(width_px) - 0.5, float(height_px) - 0.5


def load_homography(
    path: str | Path,
    pixel_order: PixelOrder,
    homography_input: HomographyInput = "image",
    image_size_px: tuple[float, float] | None = None,
) -> Homography:
    """Read a whitespace-separated 3x3 ``H.txt``.

    The settings (``pixel_order``, ``homography_input``) are checked by the caller, which knows
    their config keys (:func:`factory.sources.parsing.scene_homography`).

    Raises:
        InputFileError: the file is missing, not 3x3 numbers, non-finite, or singular.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "homography file not found")
    try:
        matrix = np.loadtxt(path, dtype=np.float64)
    except ValueError as exc:
        raise InputFileError(path, f"not a 3x3 matrix of numbers ({exc})") from None
    if matrix.shape != (3, 3):
        raise InputFileError(path, f"expected a 3x3 matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise InputFileError(path, "homography has non-finite entries")
    scale = np.abs(matrix).max()
    if scale == 0 or np.linalg.cond(matrix / scale) > 1 / _SINGULAR_RCOND:
        raise InputFileError(path, "homography is singular (cannot map pixels to metres)")
    size = None if image_size_px is None else (float(image_size_px[0]), float(image_size_px[1]))
    return Homography(matrix=matrix, pixel_order=pixel_order, source=str(path), input=homography_input,
                      image_size_px=size)
