"""Which obstacle edges may lie within reach of a point: a static lookup grid built once.

For many agents the all-pairs (agent, edge) test of :meth:`ObstacleSegments.neighbours` grows as
agents x edges; the grid lists, for each square cell, the edges that come within ``reach_m`` of
some point of the cell, so an agent's candidates are one lookup (a superset: the exact distance
test follows). Cells are stored compressed (CSR): ``edges[starts[c]:starts[c + 1]]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

CELL_M: Final = 0.5  # cell side: candidates within reach + 0.35 m; ~30 % faster than 1 m cells on ETH


@dataclass(frozen=True)
class EdgeGrid:
    """Attributes:
    origin_m: (2,) lower-left corner of cell (0, 0), metres.
    shape: (rows, cols) of cells; points outside have no candidate (every edge is out of reach).
    starts: (rows * cols + 1,) int64 offsets into ``edges`` per flat cell (row-major).
    edges: int64 edge indices, ascending within each cell.
    reach_m: the distance the lists cover, metres.
    """

    origin_m: np.ndarray
    shape: tuple[int, int]
    starts: np.ndarray
    edges: np.ndarray
    reach_m: float

    @classmethod
    def build(cls, a_m: np.ndarray, b_m: np.ndarray, reach_m: float) -> EdgeGrid:
        """Grid for the segments ``a_m[i]``-``b_m[i]`` ((E, 2) metres) and a reach in metres."""
        pad = reach_m + CELL_M
        origin = np.minimum(a_m, b_m).min(axis=0) - pad
        top = np.maximum(a_m, b_m).max(axis=0) + pad
        cols, rows = (int(n) for n in np.ceil((top - origin) / CELL_M))
        # Every (edge, cell) pair of the cells overlapping the edge's box grown by the reach.
        lo = np.floor((np.minimum(a_m, b_m) - reach_m - origin) / CELL_M).astype(np.int64)
        hi = np.floor((np.maximum(a_m, b_m) + reach_m - origin) / CELL_M).astype(np.int64)
        span = hi - lo + 1  # (E, 2) columns and rows of each box
        count = span[:, 0] * span[:, 1]
        edge = np.repeat(np.arange(len(a_m)), count)
        k = np.arange(len(edge)) - np.repeat(np.cumsum(count) - count, count)
        col, row = lo[edge, 0] + k % span[edge, 0], lo[edge, 1] + k // span[edge, 0]
        centre = origin + (np.column_stack([col, row]) + 0.5) * CELL_M
        near = _dist_sq(a_m[edge], b_m[edge], centre) <= (reach_m + CELL_M * math.sqrt(0.5)) ** 2
        flat = (row * cols + col)[near]
        order = np.argsort(flat, kind="stable")  # stable: edges stay ascending within a cell
        starts = np.concatenate([[0], np.cumsum(np.bincount(flat, minlength=rows * cols))])
        return cls(origin, (rows, cols), starts, edge[near][order], float(reach_m))

    def candidates(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, edges): every point index (ascending) with each edge listed in its cell."""
        cell = np.floor((points_m - self.origin_m) / CELL_M).astype(np.int64)
        rows, cols = self.shape
        inside = (cell[:, 0] >= 0) & (cell[:, 0] < cols) & (cell[:, 1] >= 0) & (cell[:, 1] < rows)
        flat = np.where(inside, cell[:, 1] * cols + cell[:, 0], 0)
        first = self.starts[flat]
        count = np.where(inside, self.starts[flat + 1] - first, 0)
        point = np.repeat(np.arange(len(points_m)), count)
        k = np.arange(len(point)) - np.repeat(np.cumsum(count) - count, count)
        return point, self.edges[first[point] + k]


def _dist_sq(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N,) squared distance from points ``c`` to segments ``a``-``b``, all (N, 2)."""
    ab, ac = b - a, c - a
    r = np.clip((ac * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300), 0.0, 1.0)
    off = ac - r[:, None] * ab
    return (off * off).sum(axis=1)
