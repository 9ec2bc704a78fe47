"""Image-pixel <-> world-metre homographies (applied once, at the dataset border).

Datasets ship a 3x3 matrix ``H`` mapping homogeneous image coordinates to world metres.
Which image axis comes first differs between datasets, so every scene states its
``pixel_order``: ``"col_row"`` means ``H @ [u, v, 1]`` with ``u`` the column (x to the right)
and ``v`` the row (y down); ``"row_col"`` means ``H @ [v, u, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import numpy as np

from common.errors import InputFileError

PixelOrder = Literal["col_row", "row_col"]
# Below this |det| (relative to the matrix scale) a homography cannot be inverted reliably.
_SINGULAR_RCOND: Final = 1e-12


@dataclass(frozen=True)
class Homography:
    """A pixel -> world homography.

    Attributes:
        matrix: (3, 3) float64, maps ``[a, b, 1]`` image coordinates to world metres.
        pixel_order: which image axis is ``a`` (see module docstring).
        source: file it was read from (for error messages).
    """

    matrix: np.ndarray
    pixel_order: PixelOrder  # scene.pixel_order
    source: str = "<memory>"

    def pixels_to_world(self, cols_rows: np.ndarray) -> np.ndarray:
        """Map pixels to world metres.

        Args:
            cols_rows: (N, 2) float, image ``(column, row)`` coordinates, whatever the order.

        Returns:
            (N, 2) float64 world ``(x, y)`` in metres.
        """
        pts = np.asarray(cols_rows, dtype=np.float64).reshape(-1, 2)
        if self.pixel_order == "row_col":
            pts = pts[:, ::-1]
        return _apply(self.matrix, pts)

    def world_to_pixels(self, xy_m: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`pixels_to_world`: (N, 2) metres -> (N, 2) ``(column, row)``."""
        pts = _apply(np.linalg.inv(self.matrix), np.asarray(xy_m, dtype=np.float64).reshape(-1, 2))
        return pts[:, ::-1] if self.pixel_order == "row_col" else pts


def _apply(matrix: np.ndarray, pts: np.ndarray) -> np.ndarray:
    homog = np.hstack([pts, np.ones((len(pts), 1))]) @ matrix.T
    return homog[:, :2] / homog[:, 2:3]


def load_homography(path: str | Path, pixel_order: PixelOrder) -> Homography:
    """Read a whitespace-separated 3x3 ``H.txt``.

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
    if pixel_order not in ("col_row", "row_col"):
        raise InputFileError(path, f"unknown pixel_order {pixel_order!r}")
    scale = np.abs(matrix).max()
    if scale == 0 or np.linalg.cond(matrix / scale) > 1 / _SINGULAR_RCOND:
        raise InputFileError(path, "homography is singular (cannot map pixels to metres)")
    return Homography(matrix=matrix, pixel_order=pixel_order, source=str(path))
