"""Social Force Model (Helbing & Molnar 1995) in the extended form of Ferrer et al., with a visual range.

Every reactive agent ``i`` (unit mass) feels, at each control step,

    F_i  = k (v_i^0 - v_i) + sum_{j seen} f_ij + sum_{o seen} f_io
    f_ij = A   exp((d   - |r_ij|) / B)   w(phi_ij, lambda)   r_ij / |r_ij|
    f_io = A_o exp((d_o - |r_io|) / B_o) w(phi_io, lambda_o) r_io / |r_io|
    w(phi, lambda) = lambda + (1 - lambda) (1 + cos phi) / 2

and its velocity is integrated with explicit Euler, ``v_i <- clip(v_i + F_i dt, max_speed)``.
``v_i^0`` is the preferred velocity (towards the goal or the next waypoint), ``r_ij`` points from
``j`` to ``i``, ``phi`` is the angle between ``i``'s heading and the direction to ``j`` (or to the
obstacle point). Only what ``i`` can see counts: agents whose centre and obstacle points that lie
within ``view_range_m`` and within ``fov_deg`` of its heading (no occlusion test). For an obstacle
polygon, ``r_io`` runs from the nearest point of the part of its boundary inside the view sector
(exact: the sector is convex for a field of view below 180 deg); each polygon pushes once.

Parameters and where they come from (``SocialForceParams`` defaults):

=================  =========  ========================================================================
k                  2.3 1/s    Ferrer, Garrell & Sanfeliu 2013 (IROS "Robot companion: a social-force
A                  2.66 m/s2  based approach..."; ECMR "Social-aware robot navigation in urban
B                  0.79 m     environments"): the ESFM values they learned for the robot-person
d                  0.4 m      interaction (MCMC-MH on tracked volunteers; Ferrer's PhD thesis, UPC,
lambda             0.59       Sec. 4.6.1, lists them beside Luber 2010's 2, 1.25, 0.1, 0.2, 0.5 and
                              Zanlungo 2011's 4.9, 10, 0.34, 0.16, 1). DeepSocNav cites Ferrer et al.
                              for its SFM; the evaluated agent plays their robot, so the robot-person
                              values are the ones it reacts to pedestrians with.
A_o, B_o           50 m/s2,   Not published in the sources above (chosen): Helbing & Molnar 1995's
d_o, lambda_o      0.2 m,     border potential U = U0 exp(-r/R), U0 = 10 m2/s2, R = 0.2 m, whose
                   0 m, 1     force is (U0/R) exp(-r/R); isotropic (walls push whatever the heading).
weights            1, 1, 1    Ferrer's alpha/beta/gamma weights belong to the companion task (with a
                              fourth, companion force); a plain pedestrian sums the forces.
fov_deg, range     135, 7 m   DeepSocNav: the agent's visual range (the depth camera's FOV and d_max).
anticipation_s     2.0 s      Chosen, see below; 0 gives the plain central-force ESFM.
=================  =========  ========================================================================

Deviation from the plain ESFM (measured, see ``tests/crowd/test_social_force.py``): with central
forces a pedestrian walking straight at the agent pushes it only backwards, and ``A = 2.66`` is
weaker than the goal drive ``k v^0`` (~3 m/s2), so the agent walks into it (closest approach
0.04 m head-on, 0.28 m at 0.2 m lateral offset). As in Zanlungo et al. 2011 (collision
prediction, one of the ESFM variants Ferrer compares against), ``r_ij`` is therefore evaluated at
the predicted closest approach: both keep their current velocities for at most
``anticipation_s``; this turns the push sideways (closest approach ~1 m). When the predicted
miss distance is exactly zero the agent passes on its right.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from common.errors import ConfigError

_TINY_M: Final = 1e-9  # below this a distance is treated as zero (direction undefined)
_MAY_BE_ZERO: Final = ("agent_distance_m", "obstacle_distance_m", "anticipation_s")


@dataclass(frozen=True)
class SocialForceParams:
    """Social Force Model parameters (sources in the module docstring).

    Attributes:
        relaxation_per_s: k, how fast the velocity relaxes to the preferred one, 1/s.
        agent_strength_mps2: A, interaction strength at distance ``agent_distance_m``, m/s^2.
        agent_range_m: B, interaction decay length, metres.
        agent_distance_m: d, distance at which the interaction equals A (about two radii), metres.
        agent_anisotropy: lambda in [0, 1], weight of agents behind (1 = isotropic).
        obstacle_strength_mps2: A_o, m/s^2.
        obstacle_range_m: B_o, metres.
        obstacle_distance_m: d_o, metres (distance from the agent's centre to the obstacle point).
        obstacle_anisotropy: lambda_o in [0, 1].
        fov_deg: field of view centred on the heading, degrees, in (0, 180).
        view_range_m: only agent centres and obstacle points this close are seen, metres.
        anticipation_s: horizon of the closest-approach prediction, seconds (0 = none).
    """

    relaxation_per_s: float = 2.3
    agent_strength_mps2: float = 2.66
    agent_range_m: float = 0.79
    agent_distance_m: float = 0.4
    agent_anisotropy: float = 0.59
    obstacle_strength_mps2: float = 50.0
    obstacle_range_m: float = 0.2
    obstacle_distance_m: float = 0.0
    obstacle_anisotropy: float = 1.0
    fov_deg: float = 135.0
    view_range_m: float = 7.0
    anticipation_s: float = 2.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = math.isfinite(value) and (value >= 0 if f.name in _MAY_BE_ZERO else value > 0)
            if not ok:
                low = ">= 0" if f.name in _MAY_BE_ZERO else "> 0"
                raise ConfigError(f"sfm.{f.name}", f"must be finite and {low}, got {value}")
        for name in ("agent_anisotropy", "obstacle_anisotropy"):
            if getattr(self, name) > 1:
                raise ConfigError(f"sfm.{name}", f"must be in [0, 1], got {getattr(self, name)}")
        if self.fov_deg >= 180:
            raise ConfigError("sfm.fov_deg", f"must be in (0, 180), got {self.fov_deg}")


class SocialForceModel:
    """Social-force velocities for a crowd among static obstacle polygons.

    Args:
        params: model parameters.
        obstacles: obstacle polygons, each (K, 2) world metres (K >= 2; closed implicitly).
    """

    def __init__(self, params: SocialForceParams | None = None, obstacles: Sequence[ArrayLike] = ()) -> None:
        self.params = params or SocialForceParams()
        self._seg_a, self._seg_b, self._seg_owner = _segments(obstacles)

    def step_velocities(
        self,
        positions_m: ArrayLike,
        velocities_mps: ArrayLike,
        headings_rad: ArrayLike,
        pref_velocities_mps: ArrayLike,
        max_speeds_mps: ArrayLike,
        dt_s: float,
        reactive_mask: ArrayLike | None = None,
    ) -> np.ndarray:
        """New velocities after one Euler step of ``dt_s`` (positions are not changed).

        Args:
            positions_m: (N, 2) metres.
            velocities_mps: (N, 2) current velocities, m/s.
            headings_rad: (N,) facing directions (what each agent sees), counter-clockwise from +x.
            pref_velocities_mps: (N, 2) preferred velocities, m/s.
            max_speeds_mps: (N,) or scalar speed limit, m/s.
            dt_s: step, seconds (> 0).
            reactive_mask: (N,) bool; non-reactive agents (replayed pedestrians) are seen by the
                others and get their preferred velocity back unchanged. ``None`` = all reactive.

        Returns:
            (N, 2) float64 velocities, m/s; a reactive agent's speed never exceeds its limit.
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        pos = np.asarray(positions_m, float).reshape(-1, 2)
        n = len(pos)
        vel = np.asarray(velocities_mps, float).reshape(n, 2)
        pref = np.asarray(pref_velocities_mps, float).reshape(n, 2)
        reactive = np.ones(n, bool) if reactive_mask is None else np.asarray(reactive_mask, bool)
        out = pref.copy()
        rows = np.flatnonzero(reactive)
        if len(rows) == 0:
            return out
        force = self.forces(pos, vel, headings_rad, pref, rows)
        new = vel[rows] + force * dt_s
        vmax = np.broadcast_to(np.asarray(max_speeds_mps, float), (n,))[rows]
        speed = np.hypot(new[:, 0], new[:, 1])
        over = speed > vmax
        new[over] *= (vmax[over] / speed[over])[:, None]
        out[rows] = new
        return out

    def forces(
        self, pos: np.ndarray, vel: np.ndarray, headings_rad: ArrayLike, pref: np.ndarray, rows: np.ndarray
    ) -> np.ndarray:
        """(R, 2) total force (acceleration, m/s^2) on the agents ``rows`` (see module docstring)."""
        p = self.params
        heading = np.broadcast_to(np.asarray(headings_rad, float), (len(pos),))[rows]
        unit = np.column_stack([np.cos(heading), np.sin(heading)])
        drive = p.relaxation_per_s * (pref[rows] - vel[rows])
        return drive + agent_forces(p, pos, vel, unit, rows) + self._obstacle_forces(pos[rows], unit)

    def _obstacle_forces(self, pos: np.ndarray, unit: np.ndarray) -> np.ndarray:
        p = self.params
        if len(self._seg_a) == 0:
            return np.zeros_like(pos)
        point, seen = nearest_visible_points(
            pos, unit, self._seg_a, self._seg_b, math.radians(p.fov_deg) / 2, p.view_range_m
        )
        rows, segs = _nearest_per_owner(pos, point, seen, self._seg_owner)
        away = pos[rows] - point[rows, segs]
        dist = np.maximum(np.hypot(away[:, 0], away[:, 1]), _TINY_M)
        cos_phi = -np.einsum("ij,ij->i", unit[rows], away) / dist
        weight = _anisotropy(cos_phi, p.obstacle_anisotropy)
        magnitude = p.obstacle_strength_mps2 * np.exp((p.obstacle_distance_m - dist) / p.obstacle_range_m) * weight
        out = np.zeros_like(pos)
        np.add.at(out, rows, (magnitude / dist)[:, None] * away)
        return out


def _anisotropy(cos_phi: np.ndarray, lam: float) -> np.ndarray:
    """w(phi) = lambda + (1 - lambda) (1 + cos phi) / 2: 1 straight ahead, lambda straight behind."""
    return lam + (1.0 - lam) * (1.0 + cos_phi) / 2.0


def agent_forces(
    p: SocialForceParams, pos: np.ndarray, vel: np.ndarray, unit: np.ndarray, rows: np.ndarray
) -> np.ndarray:
    """(R, 2) sum of the interaction forces the visible agents exert on the agents ``rows``.

    Args:
        p: parameters.
        pos, vel: (N, 2) everyone's positions (m) and velocities (m/s).
        unit: (R, 2) unit heading of each row agent.
        rows: (R,) indices of the agents the forces act on.
    """
    rel = pos[None, :, :] - pos[rows, None, :]  # (R, N, 2): from the agent to each other
    dist = np.hypot(rel[..., 0], rel[..., 1])
    cos_phi = np.einsum("rnk,rk->rn", rel, unit) / np.maximum(dist, _TINY_M)
    seen = (dist <= p.view_range_m) & (cos_phi >= math.cos(math.radians(p.fov_deg) / 2)) & (dist > 0)
    seen[np.arange(len(rows)), rows] = False
    if not seen.any():
        return np.zeros((len(rows), 2))
    rel_v = vel[None, :, :] - vel[rows, None, :]
    speed_sq = np.einsum("rnk,rnk->rn", rel_v, rel_v)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_close = np.where(speed_sq > 0, -np.einsum("rnk,rnk->rn", rel, rel_v) / speed_sq, 0.0)
    t_close = np.clip(t_close, 0.0, p.anticipation_s)
    ahead = rel + rel_v * t_close[..., None]  # predicted offset at the closest approach
    miss = np.hypot(ahead[..., 0], ahead[..., 1])
    right = np.broadcast_to(np.stack([unit[:, 1], -unit[:, 0]], axis=-1)[:, None, :], ahead.shape)
    push = np.where((miss > _TINY_M)[..., None], -ahead / np.maximum(miss, _TINY_M)[..., None], right)
    magnitude = p.agent_strength_mps2 * np.exp((p.agent_distance_m - miss) / p.agent_range_m)
    magnitude = np.where(seen, magnitude * _anisotropy(cos_phi, p.agent_anisotropy), 0.0)
    return np.einsum("rn,rnk->rk", magnitude, push)


def nearest_visible_points(
    pos: np.ndarray, unit: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray, half_fov_rad: float, range_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point of each segment's part inside each agent's view sector.

    The sector (apex at the agent, half-angle below 90 deg) is the intersection of two half-planes,
    so the visible part of a segment ``a + t (b - a)`` is one interval of ``t``; the squared
    distance is convex in ``t``, so its minimum over the interval is the unconstrained minimiser
    clamped into it.

    Args:
        pos: (R, 2) agent positions, metres; unit: (R, 2) unit headings.
        seg_a, seg_b: (E, 2) segment ends, metres.
        half_fov_rad: half the field of view, radians, in (0, pi/2).
        range_m: view range, metres.

    Returns:
        points (R, E, 2) metres, and seen (R, E) bool: the segment has a visible part whose
        nearest point is within ``range_m``.
    """
    c, s = math.cos(half_fov_rad), math.sin(half_fov_rad)
    left = np.column_stack([c * unit[:, 0] - s * unit[:, 1], s * unit[:, 0] + c * unit[:, 1]])
    right = np.column_stack([c * unit[:, 0] + s * unit[:, 1], -s * unit[:, 0] + c * unit[:, 1]])
    a = seg_a[None, :, :] - pos[:, None, :]  # (R, E, 2), relative to the agent
    edge = np.broadcast_to((seg_b - seg_a)[None, :, :], a.shape)
    lo, hi = np.zeros(a.shape[:2]), np.ones(a.shape[:2])
    # Inside: cross(right, x) >= 0 and cross(x, left) >= 0, each linear in t: c0 + t c1 >= 0.
    constraints = (
        (_cross(right[:, None, :], a), _cross(right[:, None, :], edge)),
        (-_cross(left[:, None, :], a), -_cross(left[:, None, :], edge)),
    )
    for c0, c1 in constraints:
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -c0 / c1
        lo = np.where(c1 > 0, np.maximum(lo, bound), lo)
        hi = np.where(c1 < 0, np.minimum(hi, bound), hi)
        never = (c1 == 0) & (c0 < 0)
        lo, hi = np.where(never, 1.0, lo), np.where(never, 0.0, hi)
    length_sq = np.maximum(np.einsum("rek,rek->re", edge, edge), _TINY_M**2)
    t_free = np.clip(-np.einsum("rek,rek->re", a, edge) / length_sq, 0.0, 1.0)
    t = np.clip(t_free, lo, np.maximum(lo, hi))
    points_rel = a + edge * t[..., None]
    dist = np.hypot(points_rel[..., 0], points_rel[..., 1])
    seen = (lo <= hi) & (dist <= range_m)
    return points_rel + pos[:, None, :], seen


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _nearest_per_owner(
    pos: np.ndarray, points: np.ndarray, seen: np.ndarray, owner: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(rows, segments) of the nearest seen segment of every (agent, polygon) pair."""
    rows, segs = np.nonzero(seen)
    if len(rows) == 0:
        return rows, segs
    gap = points[rows, segs] - pos[rows]
    dist = np.hypot(gap[:, 0], gap[:, 1])
    order = np.lexsort((dist, owner[segs], rows))
    pair = rows[order] * (int(owner.max()) + 1) + owner[segs[order]]
    _, first = np.unique(pair, return_index=True)
    keep = order[first]
    return rows[keep], segs[keep]


def _segments(polygons: Sequence[ArrayLike]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(E, 2) starts, (E, 2) ends and (E,) owning polygon of every boundary edge."""
    starts, ends, owners = [], [], []
    for index, polygon in enumerate(polygons):
        pts = np.asarray(polygon, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
            raise ValueError(f"obstacle polygon {index}: expected finite (K, 2) metres with K >= 2")
        nxt = np.roll(pts, -1, axis=0) if len(pts) > 2 else pts[::-1]
        keep = np.hypot(*(nxt - pts).T) > _TINY_M
        starts.append(pts[keep])
        ends.append(nxt[keep])
        owners.append(np.full(int(keep.sum()), index))
    if not starts:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64)
    return np.concatenate(starts), np.concatenate(ends), np.concatenate(owners).astype(np.int64)
