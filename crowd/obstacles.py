"""Static obstacles for ORCA: polygons as linked vertices, their neighbour search and ORCA lines.

Polygons follow RVO2's convention: the vertices of an obstacle run counter-clockwise (they are
reoriented here), each vertex starts the edge to the next one, and an agent only sees the edges
it is on the right of (the outside). A 2-vertex "polygon" is a two-sided wall. The lines are
RVO2's ``Agent::computeNewVelocity`` obstacle part, computed for every (agent, edge) pair at once;
RVO2's sequential "already covered by an earlier obstacle line" test is :func:`drop_covered`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from crowd.edge_grid import EdgeGrid

# Up to this many (agent, edge) pairs, testing every pair is as fast as the lookup grid
# (crowd.edge_grid). Measured on ETH (174 edges, reach 4.6 m; all pairs vs grid): 24 agents
# 161 vs 155 us, 48: 260 vs 199 us, 96: 511 vs 374 us, 192: 1011 vs 692 us.
BRUTE_FORCE_PAIRS: Final = 8192
GRID_REACH_STEP_M: Final = 0.5  # lookup grids are built for reaches rounded up to this step
RVO_EPSILON: Final = 1e-5  # RVO2's RVO_EPSILON
_MIN_EDGE_M: Final = 1e-6  # consecutive vertices closer than this are merged


@dataclass(frozen=True)
class LineSet:
    """ORCA half-planes of many agents, flat and grouped by agent (nearest source first).

    A velocity ``v`` is admissible for a line when ``det(direction, point - v) <= 0``, i.e. it
    lies on the left of the directed line.

    Attributes:
        rows: (Q,) int64 agent (row) of each line, ascending.
        px, py: (Q,) float64 a point on the line, m/s.
        dx, dy: (Q,) float64 unit direction of the line.
        ends: (Q, 4) float64 edge end points times 1 / time_horizon_obst (obstacle lines only,
            for :func:`drop_covered`), or None.
    """

    rows: np.ndarray
    px: np.ndarray
    py: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    ends: np.ndarray | None = None

    @classmethod
    def empty(cls, with_ends: bool = False) -> LineSet:
        none = np.zeros(0)
        return cls(np.zeros(0, np.int64), none, none, none, none, np.zeros((0, 4)) if with_ends else None)

    def violated_rows(self, vx: np.ndarray, vy: np.ndarray, n_rows: int) -> np.ndarray:
        """(n_rows,) bool: some line of the row excludes the row's velocity ``(vx, vy)[row]``."""
        bad = self.dx * (self.py - vy[self.rows]) - self.dy * (self.px - vx[self.rows]) > 0.0
        return np.bincount(self.rows[bad], minlength=n_rows) > 0

    def subset(self, keep: np.ndarray) -> LineSet:
        """The lines where the (Q,) bool ``keep`` is True (order kept)."""
        ends = None if self.ends is None else self.ends[keep]
        return LineSet(self.rows[keep], self.px[keep], self.py[keep], self.dx[keep], self.dy[keep], ends)

    def table(self) -> list[list[float]]:
        """All lines as Python rows ``[px, py, dx, dy(, ax, ay, bx, by)]`` for the scalar LP."""
        cols = [self.px, self.py, self.dx, self.dy]
        if self.ends is not None:
            cols += [self.ends[:, 0], self.ends[:, 1], self.ends[:, 2], self.ends[:, 3]]
        return np.stack(cols, axis=1).tolist()


@dataclass(frozen=True)
class ObstacleSegments:
    """Obstacle vertices linked into closed chains (RVO2's ``Obstacle`` list).

    Attributes:
        points: (V, 2) float64 vertex positions, metres.
        unit_dirs: (V, 2) float64 unit direction of the edge from each vertex to the next.
        convex: (V,) bool, vertex is convex (always for 2-vertex walls).
        next_idx: (V,) int64 index of the next vertex (edge ``i`` runs ``i -> next_idx[i]``).
        prev_idx: (V,) int64 index of the previous vertex.
        grids: lookup grids built so far (:meth:`neighbours`), by reach in metres.
    """

    points: np.ndarray
    unit_dirs: np.ndarray
    convex: np.ndarray
    next_idx: np.ndarray
    prev_idx: np.ndarray
    grids: dict[float, EdgeGrid] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_polygons(
        cls, polygons: Sequence[ArrayLike], bounds_m: Sequence[float] | None = None
    ) -> ObstacleSegments:
        """Build obstacles from polygons (any orientation; a closing repeat of vertex 0 is allowed).

        Args:
            polygons: (K, 2) world-metre vertex arrays, K >= 2 (K == 2: a two-sided wall).
            bounds_m: optional (xmin, xmax, ymin, ymax); adds the rectangle as an enclosing wall.

        Raises:
            ValueError: a polygon is not (K, 2), not finite, or has fewer than 2 distinct vertices.
        """
        chains = [_counter_clockwise(_clean(np.asarray(p, float), i)) for i, p in enumerate(polygons)]
        if bounds_m is not None:
            xmin, xmax, ymin, ymax = (float(b) for b in bounds_m)
            # Clockwise: the obstacle is everything outside the rectangle.
            chains.append(np.array([[xmin, ymin], [xmin, ymax], [xmax, ymax], [xmax, ymin]]))
        if not chains:
            none, idx = np.zeros((0, 2)), np.zeros(0, np.int64)
            return cls(none, none, np.zeros(0, bool), idx, idx)
        sizes = np.array([len(c) for c in chains])
        first = np.repeat(np.cumsum(sizes) - sizes, sizes)
        size = np.repeat(sizes, sizes)
        local = np.arange(len(first)) - first
        nxt, prv = first + (local + 1) % size, first + (local - 1) % size
        pts = np.concatenate(chains)
        convex = (size == 2) | (_left_of(pts[prv], pts, pts[nxt]) >= 0.0)
        edge = pts[nxt] - pts
        unit = edge / np.hypot(edge[:, 0], edge[:, 1])[:, None]
        return cls(pts, unit, convex, nxt, prv)

    def __len__(self) -> int:
        return len(self.points)

    def neighbours(self, positions_m: np.ndarray, ranges_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges each agent sees within its range, nearest first (RVO2 ``computeObstacleNeighbors``).

        An edge is seen when the agent is on its right (outside) and the edge is closer than the
        agent's range.

        Args:
            positions_m: (R, 2) agent positions, metres.
            ranges_m: (R,) search radius of each agent, metres.

        Returns:
            rows (Q,) int64 agent index and edges (Q,) int64 edge index, sorted by agent, then by
            distance from the agent to the edge.
        """
        n_rows, n_edges = len(positions_m), len(self.points)
        if n_edges == 0 or n_rows == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        if n_rows * n_edges <= BRUTE_FORCE_PAIRS:
            left, dist_sq = self._all_pairs(positions_m)
            keep = (left < 0.0) & (dist_sq < (ranges_m * ranges_m)[:, None])
            rows, edges = np.nonzero(keep)
            dist_sq = dist_sq[rows, edges]
        else:
            rows, edges = self._grid(float(ranges_m.max())).candidates(positions_m)
            a, b, pos = self.points[edges], self.points[self.next_idx[edges]], positions_m[rows]
            dist_sq = _dist_sq_point_segment(a, b, pos)
            keep = (_left_of(a, b, pos) < 0.0) & (dist_sq < ranges_m[rows] ** 2)
            rows, edges, dist_sq = rows[keep], edges[keep], dist_sq[keep]
        order = np.lexsort((dist_sq, rows))
        return rows[order], edges[order]

    def _grid(self, range_m: float) -> EdgeGrid:
        """The lookup grid covering ``range_m`` (built once per rounded-up reach)."""
        reach = math.ceil(range_m / GRID_REACH_STEP_M) * GRID_REACH_STEP_M
        if reach not in self.grids:
            self.grids[reach] = EdgeGrid.build(self.points, self.points[self.next_idx], reach)
        return self.grids[reach]

    def _all_pairs(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, E) RVO2 ``leftOf(edge start, edge end, agent)`` and squared agent-edge distance."""
        ax, ay = self.points[:, 0], self.points[:, 1]
        ex, ey = self.points[self.next_idx, 0] - ax, self.points[self.next_idx, 1] - ay
        cx, cy = pos[:, 0:1] - ax, pos[:, 1:2] - ay  # agent relative to the edge start
        left = cy * ex - cx * ey
        along = np.clip((cx * ex + cy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        off_x, off_y = cx - along * ex, cy - along * ey
        return left, off_x * off_x + off_y * off_y


def _clean(poly: np.ndarray, index: int) -> np.ndarray:
    """Drop repeated consecutive vertices (and a closing repeat); validate the shape."""
    if poly.ndim != 2 or poly.shape[1] != 2 or not np.isfinite(poly).all():
        raise ValueError(f"obstacle polygon {index}: expected finite (K, 2) metres, got shape {poly.shape}")
    step = np.hypot(*(np.roll(poly, -1, axis=0) - poly).T)
    poly = poly[step > _MIN_EDGE_M] if len(poly) > 2 else poly[: 1 + int(step[0] > _MIN_EDGE_M)]
    if len(poly) < 2:
        raise ValueError(f"obstacle polygon {index}: fewer than 2 distinct vertices")
    return poly


def _counter_clockwise(poly: np.ndarray) -> np.ndarray:
    if len(poly) < 3:
        return poly
    x, y = poly[:, 0], poly[:, 1]
    signed_area2 = np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))
    return poly if signed_area2 >= 0 else poly[::-1].copy()


def _left_of(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """RVO2 ``leftOf``: det(a - c, b - a), > 0 when c is left of the directed line a -> b."""
    return (a[:, 0] - c[:, 0]) * (b[:, 1] - a[:, 1]) - (a[:, 1] - c[:, 1]) * (b[:, 0] - a[:, 0])


def _dist_sq_point_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    ab, ac = b - a, c - a
    r = np.clip((ac[:, 0] * ab[:, 0] + ac[:, 1] * ab[:, 1]) / (ab[:, 0] ** 2 + ab[:, 1] ** 2), 0.0, 1.0)
    off_x, off_y = ac[:, 0] - r * ab[:, 0], ac[:, 1] - r * ab[:, 1]
    return off_x * off_x + off_y * off_y


def obstacle_lines(
    obstacles: ObstacleSegments, pos: np.ndarray, vel: np.ndarray, radii: np.ndarray,
    ranges_m: np.ndarray, time_horizon_obst_s: float,
) -> LineSet:
    """Obstacle ORCA lines of each agent, nearest edge first (covered edges not yet dropped).

    Args:
        obstacles: the static obstacles.
        pos, vel: (R, 2) agent positions (metres) and velocities (m/s).
        radii: (R,) agent radii, metres.
        ranges_m: (R,) obstacle search radius (RVO2: ``time_horizon_obst * max_speed + radius``).
        time_horizon_obst_s: obstacle time horizon, seconds.

    Returns:
        The lines, with ``ends`` for :func:`drop_covered`.
    """
    rows, edges = obstacles.neighbours(pos, ranges_m)
    if len(rows) == 0:
        return LineSet.empty(with_ends=True)
    inv_tau = 1.0 / time_horizon_obst_s
    p1 = obstacles.points[edges] - pos[rows]
    p2 = obstacles.points[obstacles.next_idx[edges]] - pos[rows]
    with np.errstate(divide="ignore", invalid="ignore"):
        px, py, dx, dy, has = _edge_lines(obstacles, edges, p1, p2, vel[rows], radii[rows], inv_tau)
    has &= np.isfinite(px) & np.isfinite(py) & np.isfinite(dx) & np.isfinite(dy)
    ends = inv_tau * np.concatenate([p1, p2], axis=1)
    return LineSet(rows[has], px[has], py[has], dx[has], dy[has], ends[has])


def uncovered(lines: LineSet, margins: np.ndarray) -> np.ndarray:
    """:func:`drop_covered` for every agent at once: (Q,) bool, the obstacle line is kept.

    Every (earlier line q, line j) pair of one agent is tested in one array operation (the same
    arithmetic as :func:`drop_covered`); only the lines some earlier line covers are then
    resolved in order, since a covering line counts only if it was itself kept.

    Args:
        lines: obstacle lines with ``ends``, grouped by agent, nearest first.
        margins: (R,) agent radius / obstacle time horizon per row, m/s.
    """
    q_all = len(lines.rows)
    first = np.searchsorted(lines.rows, lines.rows)  # first line of each line's agent
    earlier = np.arange(q_all) - first
    j = np.repeat(np.arange(q_all), earlier)
    q = first[j] + np.arange(len(j)) - np.repeat(np.cumsum(earlier) - earlier, earlier)
    qx, qy, ex, ey, ends = lines.px[q], lines.py[q], lines.dx[q], lines.dy[q], lines.ends[j]
    limit = margins[lines.rows[j]] - RVO_EPSILON
    covers = ((ends[:, 0] - qx) * ey - (ends[:, 1] - qy) * ex >= limit) & (
        (ends[:, 2] - qx) * ey - (ends[:, 3] - qy) * ex >= limit
    )
    keep = np.ones(q_all, bool)
    if covers.any():
        kept = [True] * q_all
        for line, by in zip(j[covers].tolist(), q[covers].tolist()):  # ascending line, so ``by`` is final
            if kept[by]:
                kept[line] = False
        keep = np.array(kept)
    return keep


def drop_covered(lines: Sequence[Sequence[float]], margin: float) -> list[tuple[float, float, float, float]]:
    """RVO2's "already covered" test: keep an obstacle line only if no earlier kept line has
    both ends of its edge at least ``margin`` (radius / time_horizon_obst) beyond it.

    Args:
        lines: one agent's obstacle lines ``[px, py, dx, dy, ax, ay, bx, by]``, nearest first.
        margin: agent radius / obstacle time horizon, m/s.
    """
    kept: list[tuple[float, float, float, float]] = []
    limit = margin - RVO_EPSILON
    for px, py, dx, dy, ax, ay, bx, by in lines:
        if not any(
            (ax - qx) * ey - (ay - qy) * ex >= limit and (bx - qx) * ey - (by - qy) * ex >= limit
            for qx, qy, ex, ey in kept
        ):
            kept.append((px, py, dx, dy))
    return kept


def _edge_lines(
    obs: ObstacleSegments, edges: np.ndarray, p1: np.ndarray, p2: np.ndarray, vel: np.ndarray,
    radius: np.ndarray, inv_tau: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """RVO2's obstacle line for every (agent, edge) pair.

    Args:
        p1, p2: (Q, 2) edge start and end relative to the agent, metres.

    Returns:
        px, py, dx, dy: (Q,) line point (m/s) and direction; has: (Q,) bool, a line exists.
    """
    o1, o2 = edges, obs.next_idx[edges]
    p1x, p1y, p2x, p2y = p1[:, 0], p1[:, 1], p2[:, 0], p2[:, 1]
    sx, sy = p2x - p1x, p2y - p1y
    s = -(p1x * sx + p1y * sy) / (sx * sx + sy * sy)
    dist_sq_line = (p1x + s * sx) ** 2 + (p1y + s * sy) ** 2
    r_sq = radius * radius
    hit_left = (s < 0) & (p1x * p1x + p1y * p1y <= r_sq)
    hit_right = ~hit_left & (s > 1) & (p2x * p2x + p2y * p2y <= r_sq)
    hit_edge = ~hit_left & ~hit_right & (s >= 0) & (s < 1) & (dist_sq_line <= r_sq)
    lines = _free_edge_lines(obs, o1, o2, p1, p2, s, dist_sq_line, vel, radius, inv_tau)
    collide = hit_left | hit_right | hit_edge
    if not collide.any():
        return lines
    # Already colliding: a line through the origin pushing straight away from the vertex / edge.
    ux, uy = obs.unit_dirs[o1, 0], obs.unit_dirs[o1, 1]
    vx_, vy_ = np.where(hit_left, p1x, p2x), np.where(hit_left, p1y, p2y)
    norm = np.hypot(vx_, vy_)
    hit_dx = np.where(hit_edge, -ux, -vy_ / norm)
    hit_dy = np.where(hit_edge, -uy, vx_ / norm)
    det_next = p2x * obs.unit_dirs[o2, 1] - p2y * obs.unit_dirs[o2, 0]  # det(p2, unit_dir[o2])
    hit_has = np.where(hit_left, obs.convex[o1], ~hit_right | (obs.convex[o2] & (det_next >= 0)))
    px, py, dx, dy, has = lines
    return (
        np.where(collide, 0.0, px), np.where(collide, 0.0, py),
        np.where(collide, hit_dx, dx), np.where(collide, hit_dy, dy), np.where(collide, hit_has, has),
    )


def _free_edge_lines(
    obs: ObstacleSegments, o1: np.ndarray, o2: np.ndarray, p1: np.ndarray, p2: np.ndarray,
    s: np.ndarray, dist_sq_line: np.ndarray, vel: np.ndarray, r: np.ndarray, inv_tau: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Line of a not-yet-colliding pair: the nearest part of the truncated velocity obstacle."""
    conv, unit = obs.convex, obs.unit_dirs
    oblique = dist_sq_line <= r * r  # viewed obliquely: a single vertex defines the obstacle
    seen_left, seen_right = oblique & (s < 0), oblique & (s > 1)
    same = seen_left | seen_right
    skip = (seen_left & ~conv[o1]) | (seen_right & ~conv[o2])
    v1, v2 = np.where(seen_right, o2, o1), np.where(seen_left, o1, o2)  # RVO2 obstacle1/2 after
    ax, ay = np.where(seen_right, p2[:, 0], p1[:, 0]), np.where(seen_right, p2[:, 1], p1[:, 1])
    bx, by = np.where(seen_left, p1[:, 0], p2[:, 0]), np.where(seen_left, p1[:, 1], p2[:, 1])
    lx, ly, rx, ry, left_foreign, right_foreign = _legs(obs, o1, v1, v2, ax, ay, bx, by, r)
    # Cut-off centres; w_* = velocity relative to them.
    lcx, lcy, rcx, rcy = inv_tau * ax, inv_tau * ay, inv_tau * bx, inv_tau * by
    cx, cy = rcx - lcx, rcy - lcy
    wlx, wly, wrx, wry = vel[:, 0] - lcx, vel[:, 1] - lcy, vel[:, 0] - rcx, vel[:, 1] - rcy
    t = np.where(same, 0.5, (wlx * cx + wly * cy) / (cx * cx + cy * cy))
    t_left, t_right = wlx * lx + wly * ly, wrx * rx + wry * ry
    on_left_circle = ((t < 0) & (t_left < 0)) | (same & (t_left < 0) & (t_right < 0))
    on_circle = on_left_circle | ((t > 1) & (t_right < 0))
    dist_cut = np.where((t < 0) | (t > 1) | same, np.inf, (wlx - t * cx) ** 2 + (wly - t * cy) ** 2)
    dist_left = np.where(t_left < 0, np.inf, (wlx - t_left * lx) ** 2 + (wly - t_left * ly) ** 2)
    dist_right = np.where(t_right < 0, np.inf, (wrx - t_right * rx) ** 2 + (wry - t_right * ry) ** 2)
    on_cut = (dist_cut <= dist_left) & (dist_cut <= dist_right)
    on_left = ~on_cut & (dist_left <= dist_right)
    # Projection on a cut-off circle ...
    wx, wy = np.where(on_left_circle, wlx, wrx), np.where(on_left_circle, wly, wry)
    w_len = np.hypot(wx, wy)
    cdx, cdy = wy / w_len, -wx / w_len
    # ... or on the cut-off line or a leg.
    ldx = np.where(on_cut, -unit[v1, 0], np.where(on_left, lx, -rx))
    ldy = np.where(on_cut, -unit[v1, 1], np.where(on_left, ly, -ry))
    base_left = on_circle & on_left_circle | ~on_circle & (on_cut | on_left)
    dx, dy = np.where(on_circle, cdx, ldx), np.where(on_circle, cdy, ldy)
    # Both cases: point = cut-off centre + r / tau * (direction rotated by +90 degrees).
    px = np.where(base_left, lcx, rcx) - r * inv_tau * dy
    py = np.where(base_left, lcy, rcy) + r * inv_tau * dx
    foreign = np.where(on_left, left_foreign, ~on_cut & right_foreign)
    has = ~skip & (on_circle | ~foreign)
    return px, py, dx, dy, has


def _legs(
    obs: ObstacleSegments, o1: np.ndarray, v1: np.ndarray, v2: np.ndarray,
    ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray, r: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Left / right leg directions of the velocity obstacle and whether each is "foreign".

    Legs are the tangents from the agent past the disc of radius ``r`` around vertex ``v1`` (at
    ``a`` relative to the agent, left) and ``v2`` (at ``b``, right); a non-convex vertex extends
    the edge ``o1`` instead. A convex vertex's leg never points into the neighbouring edge: it is
    then replaced by that edge's direction and marked foreign (no line when the velocity projects
    on it: the neighbouring edge takes care of it).

    Returns:
        lx, ly, rx, ry: (Q,) unit leg directions; left_foreign, right_foreign: (Q,) bool.
    """
    conv, unit = obs.convex, obs.unit_dirs
    ux, uy = unit[o1, 0], unit[o1, 1]
    a_sq, b_sq = ax * ax + ay * ay, bx * bx + by * by
    leg_a, leg_b = np.sqrt(np.maximum(a_sq - r * r, 0.0)), np.sqrt(np.maximum(b_sq - r * r, 0.0))
    conv1, conv2 = conv[v1], conv[v2]
    lx = np.where(conv1, (ax * leg_a - ay * r) / a_sq, -ux)
    ly = np.where(conv1, (ax * r + ay * leg_a) / a_sq, -uy)
    rx = np.where(conv2, (bx * leg_b + by * r) / b_sq, ux)
    ry = np.where(conv2, (-bx * r + by * leg_b) / b_sq, uy)
    nx, ny = -unit[obs.prev_idx[v1], 0], -unit[obs.prev_idx[v1], 1]
    left_foreign = conv1 & (lx * ny - ly * nx >= 0)
    lx, ly = np.where(left_foreign, nx, lx), np.where(left_foreign, ny, ly)
    mx, my = unit[v2, 0], unit[v2, 1]
    right_foreign = conv2 & (rx * my - ry * mx <= 0)
    rx, ry = np.where(right_foreign, mx, rx), np.where(right_foreign, my, ry)
    return lx, ly, rx, ry, left_foreign, right_foreign
