"""Global paths through free space: occupancy grid, shortest grid path, line-of-sight smoothing.

The grid is conservative: a cell is free only if *every* point of its square keeps at least
``clearance_m`` from every obstacle and from the scene bounds. Consequently a straight segment
that only crosses free cells keeps the clearance everywhere, so the smoothed path is exact, not
merely "cell centres are clear" (line of sight is one GEOS test of many segments against the
union of the blocked cells, which also rejects a segment merely touching one). Diagonal moves
between free cells are allowed (they touch the shared corner, which is clear). Free cells are
grouped into 8-connected components once, so reachability is a lookup and an unreachable goal
fails at once instead of after a full search.

The shortest 8-connected path comes from scipy's Dijkstra (C) on a sparse graph of the grid
built once: an A* in pure Python (heapq, octile heuristic) was 4-5x slower than a full Dijkstra
on the ETH map. The search is bidirectional and bounded: an upper bound ``U`` of the path length
comes from distances to a few landmark cells computed once (``d(s, k) + d(k, g)``), and a Dijkstra
from each end stopped at ``U / 2`` plus one move reaches a common cell of a shortest path (the
cell of the path where the distance from the start first reaches half the length) — the two
balls cover a fraction of the cells one full search settles (1.3 instead of 2.7 ms on ETH).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import shapely
from numpy.typing import ArrayLike
from scipy import ndimage, sparse
from scipy.sparse.csgraph import dijkstra

from common.errors import FactoryError

LOG = logging.getLogger(__name__)

_QUAD_SEGS: Final = 8  # shapely buffer: segments per quarter circle
# Shapely's buffer puts its vertices on the circle, so its chords cut inside by this factor;
# dividing the distance by it makes the polygon circumscribe the true offset (conservative).
_CHORD_FACTOR: Final = math.cos(math.pi / (4 * _QUAD_SEGS))
_SQRT2: Final = math.sqrt(2.0)
_EIGHT: Final = np.ones((3, 3), bool)  # 8-connectivity structure for ndimage.label
# The 4 "forward" grid moves (d_row, d_col, length in cells); their reverses complete the 8.
_MOVES: Final = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, _SQRT2), (1, -1, _SQRT2))
# Landmarks for the path-length bound: ~4 m apart on the ETH map (32 full searches at the first plan).
LANDMARKS: Final = 32
GOAL_DRAWS: Final = 8  # goal candidates drawn at once by sample_start_goal


class PlanningError(FactoryError):
    """No free space, a point outside free space, or no path between two points."""


@dataclass(frozen=True)
class PathFollower:
    """Walks along a path's waypoints: the current target advances when it is reached.

    Attributes:
        waypoints_m: (K, 2) float64 path from :meth:`GridPlanner.plan`, metres.
        reach_radius_m: a waypoint (other than the last) counts as reached within this distance.
    """

    waypoints_m: np.ndarray
    reach_radius_m: float

    def next_index(self, position_m: ArrayLike, index: int) -> int:
        """Index of the waypoint to head for, given the current one (start with 1)."""
        pos = np.asarray(position_m, float)
        last = len(self.waypoints_m) - 1
        index = min(index, last)
        while index < last and np.hypot(*(self.waypoints_m[index] - pos)) <= self.reach_radius_m:
            index += 1
        return index


class GridPlanner:
    """Occupancy grid of one scene for one clearance, with path planning and sampling.

    Args:
        polygons: obstacle polygons, (K, 2) world-metre arrays (K == 1: a point, K == 2: a wall).
        bounds_m: (xmin, xmax, ymin, ymax) of the walkable area, metres.
        clearance_m: minimum distance kept from obstacles and bounds (agent radius + margin).
        resolution_m: grid cell size, metres (the callers' configs: ``synthetic.planner_resolution_m``,
            the evaluator's planner settings).

    Raises:
        PlanningError: no cell is free.
        ValueError: bad bounds, clearance, resolution or polygon shape.
    """

    def __init__(
        self,
        polygons: Sequence[ArrayLike],
        bounds_m: Sequence[float],
        clearance_m: float,
        resolution_m: float,
    ) -> None:
        xmin, xmax, ymin, ymax = (float(b) for b in bounds_m)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"bounds_m must be (xmin, xmax, ymin, ymax) with max > min, got {bounds_m}")
        if not (clearance_m >= 0 and resolution_m > 0):
            raise ValueError(f"need clearance_m >= 0 and resolution_m > 0, got {clearance_m}, {resolution_m}")
        self.bounds_m = (xmin, xmax, ymin, ymax)
        self.clearance_m = float(clearance_m)
        self.resolution_m = float(resolution_m)
        # (rows, cols); cells cover the bounds, the last ones may stick out (and are then blocked).
        self.shape = (_cells(ymax - ymin, resolution_m), _cells(xmax - xmin, resolution_m))
        self.free = self._rasterise(polygons)
        self._labels, n_components = ndimage.label(self.free, structure=_EIGHT)
        self._free_cells = np.flatnonzero(self.free)
        if len(self._free_cells) == 0:
            raise PlanningError(
                f"no free space: clearance {clearance_m} m leaves no cell of {resolution_m} m free "
                f"within bounds {self.bounds_m}"
            )
        self._free_centres = self.cell_centre(*np.divmod(self._free_cells, self.shape[1]))
        by_label = np.argsort(self._labels.ravel()[self._free_cells], kind="stable")
        sizes = np.bincount(self._labels.ravel()[self._free_cells], minlength=n_components + 1)
        self._components = np.split(by_label, np.cumsum(sizes)[:-1])  # label -> indices of its free cells
        # For snapping a point that is not in a free cell to the nearest free cell.
        self._nearest_free = ndimage.distance_transform_edt(
            ~self.free, return_distances=False, return_indices=True
        )
        self._graph = _grid_graph(self.free)
        self._landmark_dist: np.ndarray | None = None  # (K, H*W), on the first search
        self._blocked: shapely.Geometry | None = None  # for visible_many, on the first test
        self._origin_m, self._grid_cols_rows = np.array([xmin, ymin]), np.array([self.shape[1], self.shape[0]])
        LOG.debug("grid %s: %d free cells in %d components", self.shape, len(self._free_cells), n_components)

    def _rasterise(self, polygons: Sequence[ArrayLike]) -> np.ndarray:
        """(H, W) bool free mask."""
        res, (xmin, xmax, ymin, ymax) = self.resolution_m, self.bounds_m
        xs = xmin + (np.arange(self.shape[1]) + 0.5) * res
        ys = ymin + (np.arange(self.shape[0]) + 0.5) * res
        inset = self.clearance_m + 0.5 * res  # whole cell inside the bounds shrunk by the clearance
        free_x = (xs >= xmin + inset) & (xs <= xmax - inset)
        free = ((ys >= ymin + inset) & (ys <= ymax - inset))[:, None] & free_x[None, :]
        shapes = [_to_geometry(np.asarray(p, float), i) for i, p in enumerate(polygons)]
        if shapes and free.any():
            reach = (self.clearance_m + res / _SQRT2) / _CHORD_FACTOR  # + half the cell diagonal
            blocked = shapely.union_all(shapes).buffer(reach, quad_segs=_QUAD_SEGS)
            shapely.prepare(blocked)
            iy, ix = np.nonzero(free)
            free[iy, ix] = ~shapely.contains_xy(blocked, xs[ix], ys[iy])
        return free

    # -- cells and points ------------------------------------------------------------------

    def cell_of(self, points_m: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) int64 cell indices of (M, 2) points (may lie outside the grid)."""
        pts = np.asarray(points_m, float).reshape(-1, 2)
        col = np.floor((pts[:, 0] - self.bounds_m[0]) / self.resolution_m).astype(np.int64)
        row = np.floor((pts[:, 1] - self.bounds_m[2]) / self.resolution_m).astype(np.int64)
        return row, col

    def is_free(self, points_m: ArrayLike) -> np.ndarray:
        """(M,) bool: the point's cell is free (so the point keeps the clearance)."""
        row, col = self.cell_of(points_m)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        out = np.zeros(len(row), bool)
        out[inside] = self.free[row[inside], col[inside]]
        return out

    def cell_centre(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray:
        """(..., 2) world-metre centre of cells."""
        x = self.bounds_m[0] + (np.asarray(col) + 0.5) * self.resolution_m
        y = self.bounds_m[2] + (np.asarray(row) + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def reachable(self, a_m: ArrayLike, b_m: ArrayLike) -> bool:
        """Both points are in free cells of the same connected component."""
        points = np.stack([np.asarray(a_m, float), np.asarray(b_m, float)])
        if not self.is_free(points).all():
            return False
        labels = self._labels[self.cell_of(points)]
        return bool(labels[0] == labels[1])

    def visible(self, a_m: ArrayLike, b_m: ArrayLike) -> bool:
        """The straight segment a-b touches free cells only (so it keeps the clearance)."""
        a, b = np.asarray(a_m, float).reshape(1, 2), np.asarray(b_m, float).reshape(1, 2)
        return bool(self.visible_many(a, b)[0])

    def visible_many(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """(M,) bool: segment ``a_m[i]``-``b_m[i]`` touches free cells only, for (M, 2) ends.

        Both ends must lie on the grid (then so does the segment), and one GEOS test checks all
        segments against the closed union of the blocked cells (built once): a segment that only
        touches a blocked cell's border (at a corner, along a side) counts as blocked too.
        """
        if self._blocked is None:
            self._blocked = self._blocked_shape()
        ends = np.stack([np.asarray(a_m, float), np.asarray(b_m, float)], axis=1)  # (M, 2, 2)
        cells = (ends - self._origin_m) / self.resolution_m  # as in cell_of: on the grid if in [0, shape)
        on_grid = ((cells >= 0.0) & (cells < self._grid_cols_rows)).all(axis=(1, 2))
        return on_grid & ~shapely.intersects(self._blocked, shapely.linestrings(ends))

    def _blocked_shape(self) -> shapely.Geometry:
        """Union of the blocked cells (merged into runs along rows), prepared."""
        res, (xmin, _, ymin, _) = self.resolution_m, self.bounds_m
        edges = np.diff(np.pad(~self.free, ((0, 0), (1, 1))).astype(np.int8), axis=1)
        row, start = np.nonzero(edges == 1)  # runs of blocked cells, row-major: starts and ends pair up
        _, stop = np.nonzero(edges == -1)
        runs = shapely.box(xmin + start * res, ymin + row * res, xmin + stop * res, ymin + (row + 1) * res)
        blocked = shapely.union_all(runs)
        shapely.prepare(blocked)
        return blocked

    # -- planning --------------------------------------------------------------------------

    def plan(self, start_m: ArrayLike, goal_m: ArrayLike, snap_distance_m: float | None = None) -> np.ndarray:
        """Shortest 8-connected grid path, shortcut by line of sight into a few waypoints.

        Args:
            start_m, goal_m: (2,) world metres.
            snap_distance_m: a start or goal outside free space is moved to the nearest free cell
                if that is at most this far (default: clearance + one cell diagonal, e.g. an agent
                pushed into the inflated margin); the first / last leg then lacks the clearance.

        Returns:
            (K, 2) float64 waypoints, metres: ``start_m`` first, ``goal_m`` last (K >= 2).

        Raises:
            PlanningError: start or goal too far from free space, or no path joins them.
        """
        start, goal = np.asarray(start_m, float).reshape(2), np.asarray(goal_m, float).reshape(2)
        snap = self.clearance_m + _SQRT2 * self.resolution_m if snap_distance_m is None else snap_distance_m
        s_cell, g_cell = self._snap(start, "start", snap), self._snap(goal, "goal", snap)
        if self._labels[s_cell] != self._labels[g_cell]:
            raise PlanningError(
                f"no path from {start.tolist()} to {goal.tolist()}: no free corridor joins them"
            )
        if self.visible(start, goal):  # also proves both points lie in free cells
            return np.stack([start, goal])
        w = self.shape[1]
        cells = self._shortest_cells(s_cell[0] * w + s_cell[1], g_cell[0] * w + g_cell[1])
        rows, cols = np.divmod(np.asarray(cells), w)
        points = [start, *self.cell_centre(rows, cols), goal]
        return np.stack(self._shortcut(points))

    def _shortest_cells(self, start: int, goal: int) -> list[int]:
        """Flat indices of the cells of a shortest 8-connected path (A* as scipy's C Dijkstra).

        A heapq A* in Python took 70 ms per plan on average on the 80k-cell ETH grid (up to
        0.5 s around the buildings); a full single-source Dijkstra about 15 ms.
        """
        if self._landmark_dist is None:
            self._landmark_dist = dijkstra(self._graph, indices=_landmarks(self._free_centres, self._free_cells))
        bound = float((self._landmark_dist[:, start] + self._landmark_dist[:, goal]).min())
        limit = 0.5 * bound + _SQRT2 * (1.0 + 1e-9) if np.isfinite(bound) else np.inf
        from_start, parent_start = dijkstra(self._graph, indices=start, return_predecessors=True, limit=limit)
        from_goal, parent_goal = dijkstra(self._graph, indices=goal, return_predecessors=True, limit=limit)
        meet = int(np.argmin(from_start + from_goal))
        if not np.isfinite(from_start[meet] + from_goal[meet]):
            raise PlanningError("no grid path although both cells are in one component")  # a bug
        cells = [meet]
        while cells[-1] != start:
            cells.append(int(parent_start[cells[-1]]))
        cells.reverse()
        while cells[-1] != goal:
            cells.append(int(parent_goal[cells[-1]]))
        return cells

    def _snap(self, point: np.ndarray, name: str, snap_m: float) -> tuple[int, int]:
        """(row, col) of the free cell holding ``point``, or of the nearest free cell."""
        h, w = self.shape
        row, col = (int(i[0]) for i in self.cell_of(point))
        row_c, col_c = min(max(row, 0), h - 1), min(max(col, 0), w - 1)
        if (row, col) == (row_c, col_c) and self.free[row, col]:
            return row, col
        near = int(self._nearest_free[0][row_c, col_c]), int(self._nearest_free[1][row_c, col_c])
        gap = float(np.hypot(*(self.cell_centre(*near) - point)))
        if gap > snap_m + 0.5 * _SQRT2 * self.resolution_m:
            raise PlanningError(
                f"{name} {point.tolist()} is {gap:.2f} m from free space (clearance {self.clearance_m} m)"
            )
        return near

    def _shortcut(self, points: list[np.ndarray]) -> list[np.ndarray]:
        """String pulling: from each kept point jump to a far point still in sight.

        The farthest visible point is searched by doubling the jump, then bisecting (visibility
        along a path is not monotonic, so this is a cheap approximation of the linear scan).
        The lines of sight are tested in batches (:meth:`visible_many`): every jump of the
        doubling at once, then three levels of the bisection at once.
        """
        pts = np.asarray(points, float)
        kept, i, n = [points[0]], 0, len(points)
        while i < n - 1:
            jumps = i + 2 ** np.arange(1, max(1, (n - 1 - i).bit_length()) + 1)
            jumps = jumps[jumps < n]  # lo + step of the doubling while every jump is in sight
            seen = self.visible_many(np.broadcast_to(pts[i], (len(jumps), 2)), pts[jumps]).tolist()
            doubled = seen.index(False) if False in seen else len(seen)
            lo = int(jumps[doubled - 1]) if doubled else i + 1  # consecutive points see each other
            hi = min(lo + (lo - i), n)  # not in sight (or past the end)
            while hi - lo > 1:
                probes = _bisection_probes(lo, hi, 3)
                ends = pts[probes]
                known = dict(zip(probes, self.visible_many(np.broadcast_to(pts[i], ends.shape), ends).tolist()))
                while hi - lo > 1 and (lo + hi) // 2 in known:
                    mid = (lo + hi) // 2
                    lo, hi = (mid, hi) if known[mid] else (lo, mid)
            kept.append(points[lo])
            i = lo
        return kept

    # -- sampling --------------------------------------------------------------------------

    def sample_free_point(self, rng: np.random.Generator) -> np.ndarray:
        """(2,) float64 point drawn uniformly from free space, metres."""
        row, col = divmod(int(self._free_cells[rng.integers(len(self._free_cells))]), self.shape[1])
        return self.cell_centre(row, col) + rng.uniform(-0.5, 0.5, 2) * self.resolution_m

    def sample_start_goal(
        self, rng: np.random.Generator, min_distance_m: float, max_tries: int = 100
    ) -> tuple[np.ndarray, np.ndarray]:
        """A start and a goal in free space, at least ``min_distance_m`` apart, joined by a path.

        The start is uniform over free space; the goal is uniform over the free space of the
        start's component that is far enough: the first far one of ``GOAL_DRAWS`` cells drawn
        from the component (rejection sampling), or, if none is, one drawn from a list of all
        the far cells.

        Raises:
            PlanningError: no such pair found in ``max_tries`` starts.
        """
        near_m = min_distance_m + self.resolution_m  # + the jitter of the goal in its cell
        for _ in range(max_tries):
            start = self.sample_free_point(rng)
            members = self._components[self._labels[self.cell_of(start)][0]]
            draws = members[rng.integers(len(members), size=GOAL_DRAWS)]
            far = np.hypot(*(self._free_centres[draws] - start).T) >= near_m
            if far.any():
                goal_cell = draws[np.argmax(far)]
            else:  # little of the component is far enough: list it
                options = members[np.hypot(*(self._free_centres[members] - start).T) >= near_m]
                if not len(options):
                    continue
                goal_cell = options[rng.integers(len(options))]
            return start, self._free_centres[goal_cell] + rng.uniform(-0.5, 0.5, 2) * self.resolution_m
        raise PlanningError(
            f"no start/goal pair {min_distance_m} m apart in one free region after {max_tries} tries "
            f"(bounds {self.bounds_m}, clearance {self.clearance_m} m)"
        )


def _landmarks(centres: np.ndarray, cells: np.ndarray, count: int = LANDMARKS) -> np.ndarray:
    """Flat indices of ``count`` free cells spread over free space (greedy farthest point)."""
    chosen = [0]
    gap = np.hypot(*(centres - centres[0]).T)
    for _ in range(min(count, len(cells)) - 1):
        chosen.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.hypot(*(centres - centres[chosen[-1]]).T))
    return cells[chosen]


def _bisection_probes(lo: int, hi: int, depth: int) -> list[int]:
    """The midpoints a bisection of (lo, hi) may test in its next ``depth`` steps."""
    if depth == 0 or hi - lo <= 1:
        return []
    mid = (lo + hi) // 2
    return [mid, *_bisection_probes(mid, hi, depth - 1), *_bisection_probes(lo, mid, depth - 1)]


def _cells(extent_m: float, resolution_m: float) -> int:
    return math.ceil(extent_m / resolution_m - 1e-9)  # 1e-9: 10.0 / 0.1 is 100 cells, not 101


def _to_geometry(poly: np.ndarray, index: int) -> shapely.Geometry:
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) == 0 or not np.isfinite(poly).all():
        raise ValueError(f"obstacle polygon {index}: expected finite (K, 2) metres, got shape {poly.shape}")
    if len(poly) == 1:
        return shapely.Point(poly[0])
    if len(poly) == 2:
        return shapely.LineString(poly)
    return shapely.make_valid(shapely.Polygon(poly))


def _grid_graph(free: np.ndarray) -> sparse.csr_matrix:
    """Symmetric (H*W, H*W) sparse graph of the 8-connected moves between free cells.

    Edge weights are move lengths in cells (1 or sqrt 2); blocked cells have no edges.
    """
    h, w = free.shape
    flat = np.arange(h * w).reshape(h, w)
    src, dst, length = [], [], []
    for d_row, d_col, cells in _MOVES:
        # Cell (r, c) -> (r + d_row, c + d_col), for every r, c where both lie on the grid.
        a = (slice(0, h - d_row), slice(max(0, -d_col), w - max(0, d_col)))
        b = (slice(d_row, h), slice(max(0, d_col), w - max(0, -d_col)))
        both = free[a] & free[b]
        src.append(flat[a][both])
        dst.append(flat[b][both])
        length.append(np.full(int(both.sum()), cells))
    a_idx, b_idx, weight = np.concatenate(src), np.concatenate(dst), np.concatenate(length)
    rows, cols = np.concatenate([a_idx, b_idx]), np.concatenate([b_idx, a_idx])
    return sparse.csr_matrix((np.concatenate([weight, weight]), (rows, cols)), shape=(h * w, h * w))
