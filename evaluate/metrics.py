"""Evaluation metrics: pure functions (each defined in its docstring) and small measure objects.

All distances are centre-to-centre in the ground plane, metres. A *step* is one control step of
the closed loop, k = 0 (the start) .. K (the last state, when the episode ended); every measure
sees every step, the last one included. "Pedestrians present" at a step are the replayed
pedestrians on the grid at that frame; the replaced pedestrian is never among them.

Measures follow habitat-lab's ``reset(episode) / update(state) / result()`` pattern; the loop
holds a dict of them (:func:`standard_measures`) and merges their results into one flat dict.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from typing import Protocol

import numpy as np
import shapely
from numpy.typing import ArrayLike

from common.geometry import polyline_length_m as path_length  # the length of the polyline through the positions
from evaluate.contact_sight import ContactSight
from evaluate.types import EpisodeRules, EpisodeSpec, StepState
from factory.sources.tracks import NO_GROUP

# ---------------------------------------------------------------------------------- functions


def social_costs(distances_m: ArrayLike, radii_m: Sequence[float], costs: Sequence[float]) -> np.ndarray:
    """Cost of each pedestrian, by the innermost personal circle the agent is in.

    The agent is inside circle ``l`` when the centre distance is strictly below ``r_l``; the
    innermost such circle sets the cost (the paper's circles 0.5 / 0.75 / 1.0 m with costs
    1 / 0.5 / 0.1: 0.3 m -> 1, 0.6 m -> 0.5, 0.9 m -> 0.1, 1.0 m -> 0).

    Args:
        distances_m: (M,) centre distances to the pedestrians, metres.
        radii_m: increasing circle radii, metres; costs: one cost per circle.

    Returns:
        (M,) float64 costs.
    """
    d = np.asarray(distances_m, float).reshape(-1)
    out = np.zeros(len(d))
    for radius, cost in reversed(list(zip(radii_m, costs))):  # outermost first, inner ones overwrite
        out[d < radius] = cost
    return out


def step_social_cost(
    agent_xy_m: ArrayLike, others_xy_m: ArrayLike, radii_m: Sequence[float], costs: Sequence[float]
) -> float:
    """Per-step social cost: the sum of :func:`social_costs` over the pedestrians present.

    Args:
        agent_xy_m: (2,) agent position; others_xy_m: (M, 2) pedestrians present, metres.
        radii_m, costs: the personal circles, as for :func:`social_costs`.
    """
    others = np.asarray(others_xy_m, float).reshape(-1, 2)
    if len(others) == 0:
        return 0.0
    distances = np.hypot(*(others - np.asarray(agent_xy_m, float).reshape(1, 2)).T)
    return float(social_costs(distances, radii_m, costs).sum())


def episode_social_score(step_costs: ArrayLike) -> float:
    """Episode social score: the mean of the per-step costs over all its steps (k = 0..K)."""
    costs = np.asarray(step_costs, float)
    return float(costs.mean()) if len(costs) else float("nan")


def contact_events(contacts: Iterable[Iterable[Hashable]]) -> int:
    """Number of contact events: each maximal run of consecutive steps in contact with the same
    thing (a pedestrian key, or ``"obstacle"``) counts once.

    Args:
        contacts: per step, the keys in contact at that step.
    """
    events, previous = 0, set()
    for step in contacts:
        current = set(step)
        events += len(current - previous)
        previous = current
    return events


def displacement_errors(agent_xy_m: ArrayLike, gt_xy_m: ArrayLike) -> np.ndarray:
    """Distance to ground truth at the same timestamps while both exist: step k <-> GT sample k.

    Args:
        agent_xy_m: (K + 1, 2) agent positions; gt_xy_m: (N, 2) GT positions, both on the grid.

    Returns:
        (min(K + 1, N),) metres.
    """
    a, g = np.asarray(agent_xy_m, float).reshape(-1, 2), np.asarray(gt_xy_m, float).reshape(-1, 2)
    n = min(len(a), len(g))
    return np.hypot(*(a[:n] - g[:n]).T)


def average_displacement_error(agent_xy_m: ArrayLike, gt_xy_m: ArrayLike) -> float:
    """ADE: mean of :func:`displacement_errors`, metres."""
    errors = displacement_errors(agent_xy_m, gt_xy_m)
    return float(errors.mean()) if len(errors) else float("nan")


def distance_to(xy_m: ArrayLike, goal_m: ArrayLike) -> float:
    """Centre distance of a point to the goal (FDE uses the episode's last position), metres."""
    return float(np.hypot(*(np.asarray(xy_m, float).reshape(2) - np.asarray(goal_m, float).reshape(2))))


def path_length_ratio(agent_xy_m: ArrayLike, gt_xy_m: ArrayLike) -> float:
    """Agent path length over the whole ground-truth path length (NaN if the GT does not move)."""
    gt = path_length(gt_xy_m)
    return path_length(agent_xy_m) / gt if gt > 0 else float("nan")


def time_to_goal(goal_distances_m: ArrayLike, dt_s: float, radius_m: float) -> float:
    """Seconds from the start to the first step within ``radius_m`` of the goal (NaN if never)."""
    inside = np.flatnonzero(np.asarray(goal_distances_m, float) <= radius_m)
    return float(inside[0] * dt_s) if len(inside) else float("nan")


def nearest_distance(agent_xy_m: ArrayLike, others_xy_m: ArrayLike) -> float:
    """Smallest centre distance from the agent to the pedestrians present (inf if none), metres."""
    others = np.asarray(others_xy_m, float).reshape(-1, 2)
    if len(others) == 0:
        return float("inf")
    return float(np.hypot(*(others - np.asarray(agent_xy_m, float).reshape(1, 2)).T).min())


class ObstacleContact:
    """Whether a body touches an obstacle: its centre lies within ``body_radius_m`` of (or inside)
    any obstacle polygon (map polygons and authored footprints that block walking).

    Args:
        polygons: (K, 2) world-metre polygons.
        body_radius_m: body radius, metres.
    """

    def __init__(self, polygons: Sequence[ArrayLike], body_radius_m: float) -> None:
        shapes = [shapely.Polygon(np.asarray(p, float)) for p in polygons if len(p) >= 3]
        union = shapely.union_all([shapely.make_valid(s) for s in shapes]) if shapes else shapely.Polygon()
        self._zone = union.buffer(body_radius_m) if not union.is_empty else union
        shapely.prepare(self._zone)

    def touching(self, xy_m: ArrayLike) -> np.ndarray:
        """(N, 2) metres -> (N,) bool."""
        xy = np.asarray(xy_m, float).reshape(-1, 2)
        if self._zone.is_empty:
            return np.zeros(len(xy), bool)
        return shapely.intersects_xy(self._zone, xy[:, 0], xy[:, 1])


# ---------------------------------------------------------------------------------- measures


class Measure(Protocol):
    """One metric accumulated over an episode."""

    def reset(self, episode: EpisodeSpec) -> None: ...

    def update(self, state: StepState) -> None: ...

    def result(self) -> dict[str, float]: ...


class SocialScore:
    """``social_score``: :func:`episode_social_score` of the :func:`step_social_cost` at every step.

    With ``ignore_group_mates`` (key ``social_score_nogroup``) the pedestrians of the agent's own
    group (``groups.txt``) do not count; an agent walking alone is unaffected.
    """

    def __init__(self, radii_m: Sequence[float], costs: Sequence[float], ignore_group_mates: bool = False) -> None:
        self.ignore_group_mates, self.radii_m, self.costs = ignore_group_mates, tuple(radii_m), tuple(costs)
        self.key = "social_score_nogroup" if ignore_group_mates else "social_score"
        self._group, self._steps = NO_GROUP, []

    def reset(self, episode: EpisodeSpec) -> None:
        self._group, self._steps = episode.group_id, []

    def update(self, state: StepState) -> None:
        others = state.crowd.positions_m
        if self.ignore_group_mates and self._group != NO_GROUP:
            others = others[state.crowd.group_ids != self._group]
        self._steps.append(step_social_cost(state.position_m, others, self.radii_m, self.costs))

    def result(self) -> dict[str, float]:
        return {self.key: episode_social_score(self._steps)}


class Collisions:
    """Contact events (:func:`contact_events`): with a pedestrian (centre distance below
    ``2 x body_radius_m``) and with an obstacle (:class:`ObstacleContact`).

    Keys: ``ped_collisions``, ``obstacle_collisions``, ``collisions`` (their sum, per episode) and
    ``collided`` (1 if any, else 0).
    """

    def __init__(self, body_radius_m: float, obstacles: ObstacleContact | None = None) -> None:
        self.contact_m, self.obstacles = 2.0 * body_radius_m, obstacles
        self._peds: list[tuple[str, ...]] = []
        self._walls: list[tuple[str, ...]] = []

    def reset(self, episode: EpisodeSpec) -> None:
        self._peds, self._walls = [], []

    def update(self, state: StepState) -> None:
        self._peds.append(state.pedestrians_within(self.contact_m))
        wall = self.obstacles is not None and bool(self.obstacles.touching(state.position_m)[0])
        self._walls.append(("obstacle",) if wall else ())

    def result(self) -> dict[str, float]:
        peds, walls = contact_events(self._peds), contact_events(self._walls)
        return {"ped_collisions": float(peds), "obstacle_collisions": float(walls),
                "collisions": float(peds + walls), "collided": float(peds + walls > 0)}


class GoalReaching:
    """``success`` (1 if the agent came within ``success_radius_m`` of the goal at any step, i.e.
    before the time limit), ``time_to_goal_s`` (:func:`time_to_goal`), ``fde_m`` (distance to the
    goal at the last step), ``closest_goal_m`` (smallest distance to the goal) and ``duration_s``.
    """

    def __init__(self, success_radius_m: float) -> None:
        self.success_radius_m = success_radius_m
        self._goal, self._dt, self._distances = np.zeros(2), 0.1, []

    def reset(self, episode: EpisodeSpec) -> None:
        self._goal, self._dt, self._distances = episode.goal_m, episode.dt_s, []

    def update(self, state: StepState) -> None:
        self._distances.append(distance_to(state.position_m, self._goal))

    def result(self) -> dict[str, float]:
        d = np.asarray(self._distances)
        reached = time_to_goal(d, self._dt, self.success_radius_m)
        return {"success": float(not np.isnan(reached)), "time_to_goal_s": reached, "fde_m": float(d[-1]),
                "closest_goal_m": float(d.min()), "duration_s": (len(d) - 1) * self._dt}


class DisplacementError:
    """``ade_m``: :func:`average_displacement_error` against the replaced pedestrian's track."""

    def __init__(self) -> None:
        self._gt, self._xy = np.zeros((0, 2)), []

    def reset(self, episode: EpisodeSpec) -> None:
        self._gt, self._xy = episode.gt_positions_m, []

    def update(self, state: StepState) -> None:
        self._xy.append(state.position_m)

    def result(self) -> dict[str, float]:
        return {"ade_m": average_displacement_error(self._xy, self._gt)}


class PathLength:
    """``path_length_m`` and ``path_length_ratio``: :func:`path_length_ratio` over the ground truth
    up to where it would itself end the episode under the same rules (``EpisodeRules.gt_end_step``), so the
    replay scores exactly 1.

    Args:
        rules: the episode rules; None = the whole GT track.
    """

    def __init__(self, rules: EpisodeRules | None = None) -> None:
        self.rules = rules
        self._gt, self._xy = np.zeros((0, 2)), []

    def reset(self, episode: EpisodeSpec) -> None:
        end = len(episode.gt_positions_m) - 1 if self.rules is None else self.rules.gt_end_step(episode)
        self._gt, self._xy = episode.gt_positions_m[: end + 1], []

    def update(self, state: StepState) -> None:
        self._xy.append(state.position_m)

    def result(self) -> dict[str, float]:
        return {"path_length_m": path_length(self._xy), "path_length_ratio": path_length_ratio(self._xy, self._gt)}


class MinPedestrianDistance:
    """``min_ped_distance_m``: the smallest :func:`nearest_distance` over the steps (inf if alone)."""

    def __init__(self) -> None:
        self._min = float("inf")

    def reset(self, episode: EpisodeSpec) -> None:
        self._min = float("inf")

    def update(self, state: StepState) -> None:
        self._min = min(self._min, nearest_distance(state.position_m, state.crowd.positions_m))

    def result(self) -> dict[str, float]:
        return {"min_ped_distance_m": self._min}


def standard_measures(
    body_radius_m: float, rules: EpisodeRules, radii_m: Sequence[float], costs: Sequence[float],
    obstacles: ObstacleContact | None = None, camera_hfov_deg: float = 135.0, camera_range_m: float = 7.0,
) -> dict[str, Measure]:
    """Every measure of the report, by name (fresh objects: one set per running episode).

    Args:
        body_radius_m: every body's radius (contacts at twice it), metres.
        rules: the episode rules (success radius, where the ground truth would end).
        radii_m, costs: the social score's circles (``metrics`` config).
        obstacles: the scene's obstacle contact test (None = no obstacles).
        camera_hfov_deg, camera_range_m: the agent's camera, for :class:`evaluate.contact_sight.ContactSight`
            (defaults: the paper's 135 deg and 7 m).
    """
    return {
        "social": SocialScore(radii_m, costs),
        "social_nogroup": SocialScore(radii_m, costs, ignore_group_mates=True),
        "collisions": Collisions(body_radius_m, obstacles),
        "goal": GoalReaching(rules.success_radius_m),
        "ade": DisplacementError(),
        "path": PathLength(rules),
        "min_distance": MinPedestrianDistance(),
        "contact_sight": ContactSight(body_radius_m, camera_hfov_deg, camera_range_m),
    }
