"""ORCA local collision avoidance (van den Berg et al. 2011, as implemented in RVO2 2.0).

Every reactive agent gets one half-plane of admissible velocities per neighbouring agent
(time horizon ``time_horizon_s``) and per visible static obstacle edge (``time_horizon_obst_s``),
and picks the admissible velocity closest to its preferred one with RVO2's incremental 2D linear
program (``linearProgram1/2``); when the constraints are infeasible (dense crowd), the 3D fallback
(``linearProgram3``) minimises the largest violation of the agent constraints while keeping the
obstacle constraints hard. Differences to RVO2: neighbours that are not reactive (replayed real
pedestrians, a scripted robot) take no share of the avoidance, so the reactive agent takes all of
it (``u`` instead of ``u / 2``); obstacle neighbours come from testing all (agent, edge) pairs or,
for many pairs, a lookup grid of the edges near each cell (:mod:`crowd.edge_grid`), instead of
RVO2's obstacle BSP tree (same neighbours, no edge splitting); preferred velocities get RVO2's
symmetry-breaking noise. Agents may be split into ``groups`` that ignore each other (independent
crowds among the same obstacles, stepped in one call).

For speed the constraints are built for all agents at once with numpy, and RVO2's "already
covered" obstacle lines are dropped for all agents at once (:func:`crowd.obstacles.uncovered`);
only agents whose clipped preferred velocity violates a remaining constraint run the (plain
Python, scalar) linear program.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Final

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from common.errors import ConfigError
from crowd.obstacles import RVO_EPSILON, LineSet, ObstacleSegments, obstacle_lines, uncovered

LOG = logging.getLogger(__name__)

# A line is (point_x, point_y, direction_x, direction_y); admissible velocities lie on its left.
Line = tuple[float, float, float, float]
_MAY_BE_ZERO: Final = ("max_neighbors", "neighbor_dist_m", "symmetry_noise_mps")


@dataclass(frozen=True)
class OrcaParams:
    """ORCA parameters shared by all agents of a simulator.

    Defaults are for pedestrians: CrowdNav's ORCA humans (Chen et al. 2019) use 10 m, 10
    neighbours and 5 s horizons; the horizons are shortened to 3 s / 2 s because 5 s makes
    pedestrians swerve unnaturally early and walls repel from too far. ``radius_m`` is
    ``humans.body_radius_m`` and ``max_speed_mps`` is ``synthetic.speed_max_mps``.

    Attributes:
        neighbor_dist_m: centre-to-centre distance within which other agents are considered.
        max_neighbors: at most this many (closest) agents are considered.
        time_horizon_s: collisions with agents later than this are ignored.
        time_horizon_obst_s: collisions with static obstacles later than this are ignored.
        radius_m: default agent radius (per-agent radii can be passed to the simulator).
        max_speed_mps: default speed limit (per-agent limits are passed to each step).
        symmetry_noise_mps: preferred velocities are perturbed by a random vector of at most this
            length, as RVO2's Blocks example does, so perfectly symmetric encounters (exactly
            head-on, agents standing face to face) do not deadlock; 0 disables it.
        reactive_share: the share of each avoidance an agent takes against a reactive neighbour, in
            (0, 1]: 0.5 is ORCA's reciprocity (each of two agents does half); 1 makes every agent avoid
            as if no one else did, as it always does against a non-reactive neighbour (replayed
            pedestrians), who takes none.
    """

    neighbor_dist_m: float = 10.0
    max_neighbors: int = 10
    time_horizon_s: float = 3.0
    time_horizon_obst_s: float = 2.0
    radius_m: float = 0.2
    max_speed_mps: float = 2.0
    symmetry_noise_mps: float = 1e-4  # RVO2 examples/Blocks.cpp perturbs by up to 1e-4
    reactive_share: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low = ">= 0" if f.name in _MAY_BE_ZERO else "> 0"
            if not (math.isfinite(value) and (value >= 0 if low == ">= 0" else value > 0)):
                raise ConfigError(f"orca.{f.name}", f"must be finite and {low}, got {value}")
        if self.reactive_share > 1:
            raise ConfigError("orca.reactive_share", f"must be in (0, 1], got {self.reactive_share}")


def preferred_velocities(
    positions_m: ArrayLike, targets_m: ArrayLike, speeds_mps: ArrayLike, dt_s: float | None = None
) -> np.ndarray:
    """Velocity straight towards each target at the given speed.

    Args:
        positions_m: (N, 2) agent positions, metres.
        targets_m: (N, 2) next waypoint of each agent, metres.
        speeds_mps: (N,) or scalar preferred speed, m/s.
        dt_s: when given, an agent closer than ``speed * dt_s`` slows down to land exactly on
            its target after one step instead of overshooting it; pass it for final goals only
            (an intermediate waypoint is switched before it is reached).

    Returns:
        (N, 2) float64 preferred velocities, m/s (zero for an agent on its target).
    """
    offset = np.asarray(targets_m, float) - np.asarray(positions_m, float)
    dist = np.hypot(offset[:, 0], offset[:, 1])
    speed = np.broadcast_to(np.asarray(speeds_mps, float), dist.shape)
    if dt_s is not None:
        speed = np.minimum(speed, dist / dt_s)
    scale = np.divide(speed, dist, out=np.zeros_like(dist), where=dist > 0)
    return offset * scale[:, None]


class OrcaSimulator:
    """Computes ORCA velocities for a crowd among static obstacles.

    Args:
        params: ORCA parameters.
        obstacles: static obstacles (see :meth:`ObstacleSegments.from_polygons`); ``None`` or a
            sequence of (K, 2) polygons is converted once here.
        seed: seed of the symmetry-breaking noise; the same seed and inputs give the same
            velocities, step after step.
    """

    def __init__(
        self,
        params: OrcaParams | None = None,
        obstacles: ObstacleSegments | Sequence[ArrayLike] | None = None,
        seed: int = 0,
    ) -> None:
        self.params = params or OrcaParams()
        self._rng = np.random.default_rng(seed)
        if obstacles is None or not isinstance(obstacles, ObstacleSegments):
            obstacles = ObstacleSegments.from_polygons(obstacles or [])
        self.obstacles = obstacles

    def step_velocities(
        self,
        positions_m: ArrayLike,
        velocities_mps: ArrayLike,
        pref_velocities_mps: ArrayLike,
        max_speeds_mps: ArrayLike | None,
        dt_s: float,
        reactive_mask: ArrayLike | None = None,
        radii_m: ArrayLike | None = None,
        groups: ArrayLike | None = None,
    ) -> np.ndarray:
        """New velocities of all agents for one step of ``dt_s`` (positions are not changed).

        Args:
            positions_m: (N, 2) current positions, metres.
            velocities_mps: (N, 2) current velocities, m/s (what the neighbours observe).
            pref_velocities_mps: (N, 2) preferred velocities, m/s.
            max_speeds_mps: (N,) or scalar speed limit, m/s; ``None`` = ``params.max_speed_mps``.
            dt_s: step length, seconds (used to resolve agents that already overlap).
            reactive_mask: (N,) bool; ``False`` agents are seen by the others but not steered:
                their returned velocity is their preferred velocity, unchanged. ``None`` = all.
            radii_m: (N,) or scalar agent radii, metres; ``None`` = ``params.radius_m``.
            groups: (N,) int; agents of different groups ignore each other, as if each group
                walked alone among the same static obstacles (independent crowds simulated in
                one call). ``None`` = one group.

        Returns:
            (N, 2) float64 new velocities, m/s; a reactive agent's speed never exceeds its
            ``max_speeds_mps``.
        """
        pos = np.asarray(positions_m, float).reshape(-1, 2)
        n = len(pos)
        vel = np.asarray(velocities_mps, float).reshape(n, 2)
        pref = np.asarray(pref_velocities_mps, float).reshape(n, 2)
        p = self.params
        vmax = _per_agent(max_speeds_mps, p.max_speed_mps, n)
        radii = _per_agent(radii_m, p.radius_m, n)
        reactive = np.ones(n, bool) if reactive_mask is None else np.asarray(reactive_mask, bool)
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        out = pref.copy()
        rows = np.flatnonzero(reactive)
        if len(rows) == 0:
            return out
        lines = _agent_lines(pos, vel, radii, reactive, rows, p, dt_s, groups)
        obst = obstacle_lines(
            self.obstacles, pos[rows], vel[rows], radii[rows],
            p.time_horizon_obst_s * vmax[rows] + radii[rows], p.time_horizon_obst_s,
        )
        margin = radii[rows] / p.time_horizon_obst_s
        out[rows] = _solve(lines, obst, self._perturbed(pref[rows]), vmax[rows], margin)
        return out

    def _perturbed(self, pref: np.ndarray) -> np.ndarray:
        """(R, 2) preferred velocities plus symmetry-breaking noise (RVO2 Blocks example)."""
        if self.params.symmetry_noise_mps == 0:
            return pref
        angle = self._rng.uniform(0.0, 2.0 * np.pi, len(pref))
        length = self._rng.uniform(0.0, self.params.symmetry_noise_mps, len(pref))
        return pref + length[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])


def _per_agent(value: ArrayLike | None, default: float, n: int) -> np.ndarray:
    """(N,) float64 from ``None`` (default), a scalar or an (N,) array."""
    chosen = default if value is None else value
    return np.broadcast_to(np.asarray(chosen, float), (n,)).copy()


def _agent_lines(
    pos: np.ndarray, vel: np.ndarray, radii: np.ndarray, reactive: np.ndarray,
    rows: np.ndarray, p: OrcaParams, dt_s: float, groups: ArrayLike | None = None,
) -> LineSet:
    """ORCA lines induced by the neighbouring agents of each reactive agent (RVO2 Agent.cpp).

    Args:
        rows: (R,) indices of the reactive agents; the returned ``rows`` index into it.
        groups: (N,) int group of each agent (only agents of one group are neighbours), or None.
    """
    n = len(pos)
    k = min(p.max_neighbors + 1, n)  # + 1: the agent finds itself
    if k <= 1:
        return LineSet.empty()
    points = pos
    if groups is not None:  # a third coordinate puts every group out of the others' reach
        group = np.broadcast_to(np.asarray(groups, np.int64), (n,))
        points = np.column_stack([pos, group * (2.0 * p.neighbor_dist_m + 1.0)])
    _, nbr = cKDTree(points).query(points[rows], k=k, distance_upper_bound=p.neighbor_dist_m)
    nbr = nbr.reshape(len(rows), k)
    row, col = np.nonzero((nbr < n) & (nbr != rows[:, None]))  # row-major: nearest first
    me, other = rows[row], nbr[row, col]
    rel = pos[other] - pos[me]
    rel_v = vel[me] - vel[other]
    with np.errstate(divide="ignore", invalid="ignore"):
        dx, dy, ux, uy = _agent_line_parts(
            rel[:, 0], rel[:, 1], rel_v[:, 0], rel_v[:, 1], radii[me] + radii[other],
            1.0 / p.time_horizon_s, 1.0 / dt_s,
        )
    share = np.where(reactive[other], p.reactive_share, 1.0)  # a non-reactive neighbour does not help
    px, py = vel[me, 0] + share * ux, vel[me, 1] + share * uy
    ok = np.isfinite(px) & np.isfinite(py) & np.isfinite(dx) & np.isfinite(dy)
    return LineSet(row[ok], px[ok], py[ok], dx[ok], dy[ok])


def _agent_line_parts(
    rel_x: np.ndarray, rel_y: np.ndarray, rv_x: np.ndarray, rv_y: np.ndarray,
    comb_r: np.ndarray, inv_tau: float, inv_dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Direction (dx, dy) and smallest change ``u`` leaving the velocity obstacle, elementwise."""
    dist_sq = rel_x * rel_x + rel_y * rel_y
    comb_r_sq = comb_r * comb_r
    collide = dist_sq <= comb_r_sq
    # Not colliding: cut-off circle of the truncated cone, or one of its legs.
    w_x, w_y = rv_x - inv_tau * rel_x, rv_y - inv_tau * rel_y
    dot1 = w_x * rel_x + w_y * rel_y
    on_circle = (dot1 < 0) & (dot1 * dot1 > comb_r_sq * (w_x * w_x + w_y * w_y))
    # Colliding: cut-off circle of time dt instead.
    w_x = np.where(collide, rv_x - inv_dt * rel_x, w_x)
    w_y = np.where(collide, rv_y - inv_dt * rel_y, w_y)
    w_len = np.hypot(w_x, w_y)
    unit_x, unit_y = w_x / w_len, w_y / w_len
    grow = comb_r * np.where(collide, inv_dt, inv_tau) - w_len
    leg = np.sqrt(np.maximum(dist_sq - comb_r_sq, 0.0))
    side = np.where(rel_x * w_y - rel_y * w_x > 0, 1.0, -1.0)  # +1: project on the left leg
    leg_x = (rel_x * leg - side * rel_y * comb_r) * side / dist_sq
    leg_y = (side * rel_x * comb_r + rel_y * leg) * side / dist_sq
    proj = rv_x * leg_x + rv_y * leg_y
    circle = collide | on_circle
    dx = np.where(circle, unit_y, leg_x)
    dy = np.where(circle, -unit_x, leg_y)
    ux = np.where(circle, grow * unit_x, proj * leg_x - rv_x)
    uy = np.where(circle, grow * unit_y, proj * leg_y - rv_y)
    return dx, dy, ux, uy


def _solve(
    agents: LineSet, obst: LineSet, pref: np.ndarray, vmax: np.ndarray, margin: np.ndarray
) -> np.ndarray:
    """Per-agent linear programs.

    Args:
        agents, obst: agent and obstacle lines, rows indexing ``pref``.
        pref: (R, 2) preferred velocities, m/s.
        vmax: (R,) speed limits, m/s.
        margin: (R,) radius / time_horizon_obst, m/s (for :func:`~crowd.obstacles.uncovered`).

    Returns:
        (R, 2) new velocities, m/s.
    """
    n = len(pref)
    speed = np.hypot(pref[:, 0], pref[:, 1])
    scale = np.where(speed > vmax, vmax / np.maximum(speed, 1e-300), 1.0)
    result = pref * scale[:, None]  # RVO2: optimal velocity clipped to the max-speed circle
    # A superset of the final lines (covered obstacle lines not dropped yet) satisfied by the
    # clipped preferred velocity proves that LP2 would return it unchanged.
    vx, vy = result[:, 0], result[:, 1]
    todo = agents.violated_rows(vx, vy, n) | obst.violated_rows(vx, vy, n)
    if todo.any():  # drop the covered obstacle lines; the rest may still admit the velocity
        obst = obst.subset(todo[obst.rows])
        obst = obst.subset(uncovered(obst, margin))
        agents = agents.subset(todo[agents.rows])
        todo &= agents.violated_rows(vx, vy, n) | obst.violated_rows(vx, vy, n)
    if todo.any():
        rows = np.flatnonzero(todo)
        line_rows = np.concatenate([obst.rows, agents.rows])
        order = np.lexsort((np.repeat([0, 1], [len(obst.rows), len(agents.rows)]), line_rows))  # obstacles first
        table = np.column_stack([np.concatenate([getattr(obst, c), getattr(agents, c)]) for c in "px py dx dy".split()])
        table = table[order].tolist()
        lo, hi = np.searchsorted(line_rows[order], rows), np.searchsorted(line_rows[order], rows, "right")
        n_obst = np.bincount(obst.rows, minlength=n)[rows]
        for row, a, b, k in zip(rows.tolist(), lo.tolist(), hi.tolist(), n_obst.tolist()):
            result[row] = _linear_program(table[a:b], k, float(vmax[row]), pref[row])
    speed = np.hypot(result[:, 0], result[:, 1])  # guard against round-off only
    over = speed > vmax
    result[over] *= (vmax[over] / speed[over])[:, None]
    return result


def _linear_program(lines: list[Line], n_obst: int, radius: float, pref: np.ndarray) -> tuple[float, float]:
    """RVO2's linearProgram2 with the linearProgram3 fallback; returns the velocity (vx, vy).

    Args:
        lines: the agent's obstacle lines (the first ``n_obst``, kept hard) then agent lines.
        radius: speed limit, m/s.
        pref: (2,) preferred velocity, m/s.
    """
    opt_x, opt_y = float(pref[0]), float(pref[1])
    fail, rx, ry = _linear_program2(lines, radius, opt_x, opt_y, False)
    if fail < len(lines):
        rx, ry = _linear_program3(lines, n_obst, fail, radius, rx, ry)
    return rx, ry


def _linear_program1(
    lines: list[Line], no: int, radius: float, opt_x: float, opt_y: float, direction_opt: bool
) -> tuple[float, float] | None:
    """Optimum on line ``no`` subject to lines ``0..no-1`` and the speed circle; None if empty."""
    px, py, dx, dy = lines[no]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return None  # the max-speed circle lies entirely outside line ``no``
    root = math.sqrt(disc)
    t_left, t_right = -dot - root, -dot + root
    for qx, qy, ex, ey in lines[:no]:
        den = dx * ey - dy * ex
        num = ex * (py - qy) - ey * (px - qx)
        if -RVO_EPSILON <= den <= RVO_EPSILON:  # (almost) parallel lines
            if num < 0.0:
                return None
            continue
        t = num / den
        if den >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return None
    if direction_opt:
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:
        t = min(max(dx * (opt_x - px) + dy * (opt_y - py), t_left), t_right)
    return px + t * dx, py + t * dy


def _linear_program2(
    lines: list[Line], radius: float, opt_x: float, opt_y: float, direction_opt: bool
) -> tuple[int, float, float]:
    """Incremental 2D LP; returns (index of the first infeasible line or len(lines), vx, vy)."""
    if direction_opt:  # the optimisation direction is a unit vector
        rx, ry = opt_x * radius, opt_y * radius
    else:
        norm = math.hypot(opt_x, opt_y)
        scale = radius / norm if norm > radius else 1.0
        rx, ry = opt_x * scale, opt_y * scale
    for i, (px, py, dx, dy) in enumerate(lines):
        if dx * (py - ry) - dy * (px - rx) > 0.0:  # result violates constraint i
            new = _linear_program1(lines, i, radius, opt_x, opt_y, direction_opt)
            if new is None:
                return i, rx, ry
            rx, ry = new
    return len(lines), rx, ry


def _linear_program3(
    lines: list[Line], n_obst: int, begin: int, radius: float, rx: float, ry: float
) -> tuple[float, float]:
    """Minimise the largest violation of the agent lines, obstacle lines kept hard (RVO2)."""
    distance = 0.0
    for i in range(begin, len(lines)):
        px, py, dx, dy = lines[i]
        if dx * (py - ry) - dy * (px - rx) <= distance:
            continue
        proj: list[Line] = list(lines[:n_obst])
        for qx, qy, ex, ey in lines[n_obst:i]:
            det = dx * ey - dy * ex
            if -RVO_EPSILON <= det <= RVO_EPSILON:
                if dx * ex + dy * ey > 0.0:
                    continue  # parallel, same direction
                point_x, point_y = 0.5 * (px + qx), 0.5 * (py + qy)
            else:
                t = (ex * (py - qy) - ey * (px - qx)) / det
                point_x, point_y = px + t * dx, py + t * dy
            bx, by = ex - dx, ey - dy
            norm = math.hypot(bx, by)
            proj.append((point_x, point_y, bx / norm, by / norm))
        fail, nx, ny = _linear_program2(proj, radius, -dy, dx, True)
        if fail >= len(proj):  # else round-off: keep the current result (as RVO2 does)
            rx, ry = nx, ny
        distance = dx * (py - ry) - dy * (px - rx)
    return rx, ry
