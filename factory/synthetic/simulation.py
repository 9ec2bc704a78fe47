"""Random-goal crowd simulation on the factory's frame grid (the paper's NavMesh agents).

Agents appear over time so that ``target_agents`` walk at once until ``trajectories`` have
appeared. Each gets a random start and goal in free space (:meth:`GridPlanner.sample_start_goal`,
at least ``min_start_goal_m`` apart, the start at least ``spawn_separation_m`` from everyone
present), a global path (:meth:`GridPlanner.plan`) and a preferred speed from a truncated normal.
It walks from waypoint to waypoint (:class:`PathFollower`, switching only when the next waypoint
is in sight) with ORCA resolving conflicts with the other agents, the replayed pedestrians
(non-reactive neighbours) and the static obstacle edges. It ends within ``goal_radius_m`` of its
goal (outcome ``"goal"``) or ``timeout_s`` after it appeared (``"timeout"``).

Each frame: new agents appear in free slots (so at most ``target_agents`` are present at any
frame: the slot of an agent ending at a frame is filled at the next one), agents at their goal
or timeout end, stuck agents replan, agents being pushed have their preferred velocity turned
(``push_every_s``; off by default), ORCA chooses velocities for the step of ``dt_s`` to the
next frame, a step that would end in contact is held (:meth:`CrowdSimulation._hold_contacts`),
and everyone moves and is recorded. Everything random comes from the ``rng`` passed in and the ORCA simulator's
seeded noise, so the same inputs give the same tracks, bit for bit.

**Lanes** (for speed): without replay the population is split into ``lanes`` independent crowds
simulated side by side in one vectorised ORCA call — each lane is an ORCA group (agents of
different lanes ignore each other; all share the one scene's static obstacles) — and laid end to
end in time afterwards (lane ``l + 1`` starts the frame after lane ``l``'s last agent ended). Each
lane is exactly the one-lane model with its share of the trajectories (at least ``LANE_CROWDS``
times ``target_agents``, so a lane is more than one crowd's start and end); ORCA's per-call
overhead is shared. Replays have one timeline, so with replay there is one lane.

This module knows nothing of configs or scenes (:mod:`factory.synthetic` builds its inputs).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import shapely
from scipy.spatial import cKDTree

from crowd import (
    GridPlanner,
    ObstacleSegments,
    OrcaParams,
    OrcaSimulator,
    PathFollower,
    PlanningError,
    preferred_velocities,
)
from factory.synthetic.spec import GOAL, TIMEOUT, AgentRecord, PopulationSpec, ReplayedCrowd, SimulationSummary

log = logging.getLogger(__name__)

LANE_APART_M: Final = 1e5  # lanes are this far apart along a third axis in KD-trees: never neighbours
PUSH_STREAM: Final = 0x9057  # pushes draw from their own generator: without pushes nothing else changes
LANE_CROWDS: Final = 4  # fewer lanes than ``lanes`` if one would get fewer than 4 x target_agents agents


def scene_obstacles(polygons: Sequence[np.ndarray], bounds_m: Sequence[float]) -> ObstacleSegments:
    """ORCA's static obstacles: the polygons and the bounds (as four two-sided walls)."""
    xmin, xmax, ymin, ymax = bounds_m
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    walls = [corners[[i, (i + 1) % 4]] for i in range(4)]
    return ObstacleSegments.from_polygons([np.asarray(p, float) for p in polygons] + walls)


def _gaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B) centre distances from ``a`` (A, 2) to ``b`` (B, 2), metres."""
    return np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])


def _close_pairs(tree: cKDTree, pos: np.ndarray, limit_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, gap): pairs of one lane (``tree`` over (x, y, lane * LANE_APART_M)) closer than the limit."""
    pairs = tree.query_pairs(limit_m + 1e-9, output_type="ndarray")  # + 1e-9: the exact gap decides
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.hypot(*(pos[i] - pos[j]).T)
    close = gap < limit_m
    return i[close], j[close], gap[close]


def _nearest_gap(tree: cKDTree, pos: np.ndarray) -> float:
    """Smallest centre distance between two agents of one lane (inf if none has a lane mate)."""
    _, idx = tree.query(tree.data, k=2, distance_upper_bound=0.5 * LANE_APART_M)
    mate = idx[:, 1] < len(pos)
    return float(np.hypot(*(pos[mate] - pos[idx[mate, 1]]).T).min(initial=np.inf))


def body_blocked(polygons: Sequence[np.ndarray], radius_m: float) -> shapely.Geometry:
    """Where an agent's centre cannot be without its body touching an obstacle (prepared)."""
    shapes = [shapely.Polygon(p) if len(p) >= 3 else shapely.LineString(p) if len(p) == 2 else shapely.Point(p[0])
              for p in (np.asarray(q, float) for q in polygons)]
    blocked = shapely.union_all(shapes).buffer(radius_m)
    shapely.prepare(blocked)
    return blocked


@dataclass
class _Active:
    """Agents walking now; row ``k`` of every array and list is one agent."""

    ids: list[int] = field(default_factory=list)  # provisional id (global spawn order)
    followers: list[PathFollower] = field(default_factory=list)
    lane: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    spawned: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # frame of appearance
    targets: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # waypoint index headed for
    last_target: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # index of the goal
    anchor_frame: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # last progress check
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # lane-local metres
    vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    target_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # the waypoint headed for
    goal: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    anchor: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # position at the last check
    push_left: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # frames of the push to go
    push_turn: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the push's turn, radians

    _ROWS = ("lane", "spawned", "targets", "last_target", "anchor_frame", "speed", "pos", "vel", "target_xy",
             "goal", "anchor", "push_left", "push_turn")

    def __len__(self) -> int:
        return len(self.ids)

    def add(self, ped_id: int, lane: int, frame: int, follower: PathFollower, speed: float) -> None:
        path = follower.waypoints_m
        target = follower.next_index(path[0], 1)
        vel = preferred_velocities(path[:1], path[target][None], speed)[0]  # appears already walking
        self.ids.append(ped_id)
        self.followers.append(follower)
        row = (lane, frame, target, len(path) - 1, frame, speed, path[0], vel, path[target], path[-1], path[0], 0, 0.0)
        for name, value in zip(self._ROWS, row):
            column = getattr(self, name)
            setattr(self, name, np.concatenate([column, np.asarray(value, column.dtype)[None]]))

    def set_path(self, k: int, follower: PathFollower) -> None:
        path = follower.waypoints_m
        self.followers[k] = follower
        self.targets[k] = follower.next_index(path[0], 1)
        self.last_target[k] = len(path) - 1
        self.target_xy[k] = path[self.targets[k]]

    def keep(self, mask: np.ndarray) -> None:
        rows = np.flatnonzero(mask)
        self.ids = [self.ids[k] for k in rows]
        self.followers = [self.followers[k] for k in rows]
        for name in self._ROWS:
            setattr(self, name, getattr(self, name)[rows])


class CrowdSimulation:
    """One run of the population model (see the module docstring).

    Args:
        spec: population parameters.
        planner: free space, start/goal sampling and global paths (clearance included); its
            bounds are also walls for ORCA.
        obstacles: what blocks walking, (K, 2) world-metre polygons (K == 2: a wall).
        params: ORCA parameters (``radius_m`` for every agent and replayed pedestrian).
        rng: the only source of randomness for spawning and speeds.
        noise_seed: seed of ORCA's symmetry-breaking noise.
        replayed: pedestrians to replay; agents then appear only within their frame span.
        first_frame: frame of the first agents without replay (with replay: the replay's first).
    """

    def __init__(
        self, spec: PopulationSpec, planner: GridPlanner, obstacles: Sequence[np.ndarray], params: OrcaParams,
        rng: np.random.Generator, noise_seed: int, replayed: ReplayedCrowd | None = None, first_frame: int = 0,
    ) -> None:
        self.spec, self.planner, self.rng = spec, planner, rng
        self.replayed = replayed if replayed is not None and len(replayed.frames) else None
        self.first_frame = self.replayed.first_frame if self.replayed else first_frame
        self.last_spawn_frame = self.replayed.last_frame if self.replayed else None
        full_lanes = spec.trajectories // (LANE_CROWDS * spec.target_agents)
        self.lanes = 1 if self.replayed else max(1, min(spec.lanes, full_lanes))
        self.orca = OrcaSimulator(params, scene_obstacles(obstacles, planner.bounds_m), seed=noise_seed)
        self._push_rng = np.random.default_rng([noise_seed, PUSH_STREAM]) if spec.push_probability > 0 else None
        self._body_blocked = body_blocked(obstacles, params.radius_m)
        quota = np.full(self.lanes, spec.trajectories // self.lanes)
        quota[: spec.trajectories % self.lanes] += 1
        self._quota, self._spawned = quota, np.zeros(self.lanes, np.int64)
        self.summary = SimulationSummary()
        self._active = _Active()
        self._log_ids: list[list[int]] = []
        self._log_pos: list[np.ndarray] = []
        self._ends: dict[int, tuple[int, int, str]] = {}  # id -> (lane, spawn frame, outcome)
        self._paths: dict[int, tuple[np.ndarray, float]] = {}

    def run(self) -> list[AgentRecord]:
        """Simulate until every agent has ended; returns them by ``ped_id`` (time order)."""
        started = time.perf_counter()
        frame = self.first_frame
        while True:
            self._spawn(frame)  # slots of agents ending at this frame are filled at the next one
            self._finish(frame)
            if not (len(self._active) or self._may_spawn(frame)):
                break
            self._steer(frame)
            frame += 1
            self._active.pos = self._active.pos + self._active.vel * self.spec.dt_s
            self.summary.agent_frames += len(self._active)
            self._record(frame)
        records = self._records()
        self.summary.frames = int(max(r.frames[-1] for r in records)) - self.first_frame + 1 if records else 0
        self.summary.wall_s = time.perf_counter() - started
        return records

    def _may_spawn(self, frame: int) -> bool:
        in_span = self.last_spawn_frame is None or frame <= self.last_spawn_frame
        return in_span and bool((self._spawned < self._quota).any())

    def _replayed_at(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        if self.replayed is None:
            return np.zeros((0, 2)), np.zeros((0, 2))
        return self.replayed.at(frame)

    def _spawn(self, frame: int) -> None:
        """Fill each lane's free slots with agents whose start keeps ``spawn_separation_m`` from everyone."""
        if not self._may_spawn(frame):
            return
        started = time.perf_counter()
        active, spec = self._active, self.spec
        for lane in range(self.lanes):
            occupied = np.vstack([active.pos[active.lane == lane], self._replayed_at(frame)[0]])
            while (active.lane == lane).sum() < spec.target_agents and self._spawned[lane] < self._quota[lane]:
                pair = self._draw_start_goal(occupied)
                if pair is None:
                    break  # crowded: try again at the next step
                follower = PathFollower(self.planner.plan(*pair), reach_radius_m=spec.waypoint_reach_m)
                ped_id = self.summary.agents
                speed = float(spec.speeds.sample(self.rng)[0])
                active.add(ped_id, lane, frame, follower, speed)
                self._paths[ped_id] = (follower.waypoints_m, speed)
                self._log_ids.append([ped_id])
                self._log_pos.append(pair[0][None].copy())
                occupied = np.vstack([occupied, pair[0][None]])
                self._spawned[lane] += 1
                self.summary.agents += 1
        self.summary.plan_s += time.perf_counter() - started

    def _draw_start_goal(self, occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """A start/goal pair with the start clear of ``occupied`` (M, 2), or None after the tries."""
        for _ in range(self.spec.spawn_tries):
            start, goal = self.planner.sample_start_goal(self.rng, self.spec.min_start_goal_m)
            if len(occupied) == 0 or np.hypot(*(occupied - start).T).min() >= self.spec.spawn_separation_m:
                return start, goal
        return None

    def _advance_targets(self) -> np.ndarray:
        """(A, 2) waypoint each agent heads for; a waypoint is passed only if the next one is in
        sight (the straight walk to it keeps the body clear of obstacles)."""
        active = self._active
        reached = np.hypot(*(active.target_xy - active.pos).T) <= self.spec.waypoint_reach_m
        todo = np.flatnonzero(reached & (active.targets < active.last_target))
        wanted = {int(k): active.followers[k].next_index(active.pos[k], int(active.targets[k])) for k in todo}
        while todo.size:
            ends = np.array([active.followers[k].waypoints_m[wanted[k]] for k in todo])
            hidden = shapely.intersects(self._body_blocked, shapely.linestrings(np.stack([active.pos[todo], ends], 1)))
            for k in todo[hidden]:
                wanted[int(k)] -= 1
            todo = todo[hidden & (np.array([wanted[k] for k in todo]) > active.targets[todo])]
        for k, index in wanted.items():
            active.targets[k] = index
            active.target_xy[k] = active.followers[k].waypoints_m[index]
        return active.target_xy

    def _steer(self, frame: int) -> None:
        """ORCA velocities of the agents at ``frame`` (for the step to ``frame + 1``)."""
        active = self._active
        if not len(active):
            return
        step_s = self.spec.dt_s
        self._replan_stuck(frame)
        pref = self._push(preferred_velocities(active.pos, self._advance_targets(), active.speed, step_s))
        real_pos, real_vel = self._replayed_at(frame)
        n, r = len(active), len(real_pos)
        started = time.perf_counter()
        vel = self.orca.step_velocities(
            np.vstack([active.pos, real_pos]), np.vstack([active.vel, real_vel]), np.vstack([pref, real_vel]),
            self.spec.max_speed_mps, step_s, reactive_mask=np.arange(n + r) < n,
            groups=np.concatenate([active.lane, np.zeros(r, np.int64)]) if self.lanes > 1 else None,
        )[:n]
        self.summary.orca_s += time.perf_counter() - started
        self.summary.orca_steps += 1
        active.vel = self._hold_contacts(vel, frame + 1)

    def _push(self, pref: np.ndarray) -> np.ndarray:
        """``pref`` (A, 2) with the pushed agents' preferred velocities turned (PopulationSpec.push_every_s)."""
        if self._push_rng is None:
            return pref
        active, spec, rng = self._active, self.spec, self._push_rng
        start = (active.push_left == 0) & (rng.uniform(size=len(active)) < spec.push_probability)
        started = int(start.sum())
        if started:
            turn = np.deg2rad(spec.push_angle_deg) * rng.uniform(0.5, 1.0, started)
            active.push_turn[start] = np.where(rng.uniform(size=started) < 0.5, -turn, turn)
            active.push_left[start] = spec.push_frames
            self.summary.pushes += started
        pushed = active.push_left > 0
        if not pushed.any():
            return pref
        c, s = np.cos(active.push_turn[pushed]), np.sin(active.push_turn[pushed])
        x, y = pref[pushed, 0], pref[pushed, 1]
        pref = pref.copy()
        pref[pushed] = np.stack([c * x - s * y, s * x + c * y], axis=1)
        active.push_left[pushed] -= 1
        return pref

    def _replan_stuck(self, frame: int) -> None:
        """New global paths for agents that made less than ``replan_progress_m`` since the last check."""
        active, spec = self._active, self.spec
        due = frame - active.anchor_frame >= spec.replan_frames
        stuck = due & (np.hypot(*(active.pos - active.anchor).T) < spec.replan_progress_m)
        started = time.perf_counter()
        for k in np.flatnonzero(stuck):
            try:
                path = self.planner.plan(active.pos[k], active.goal[k])
            except PlanningError:
                continue  # pushed too far from free space to snap: keep the old path, retry later
            active.set_path(k, PathFollower(path, reach_radius_m=spec.waypoint_reach_m))
            self.summary.replans += 1
        self.summary.plan_s += time.perf_counter() - started
        active.anchor[due] = active.pos[due]
        active.anchor_frame[due] = frame

    def _hold_contacts(self, vel: np.ndarray, next_frame: int) -> np.ndarray:
        """Zero the velocity of agents whose step ends in contact (see ``contact_tolerance_m``),
        and note the smallest distances at ``next_frame``."""
        active, spec = self._active, self.spec
        limit = 2.0 * spec.radius_m - spec.contact_tolerance_m
        now = active.pos
        others = self._replayed_at(next_frame)[0]  # where the replayed pedestrians will be
        n, vel = len(now), vel.copy()
        while True:  # each round holds at least one more agent, or stops
            new = now + vel * spec.dt_s
            tree = cKDTree(np.column_stack([new, active.lane * LANE_APART_M]))
            i, j, gap = _close_pairs(tree, new, limit)
            to_others = _gaps(new, others)
            close_others = to_others < limit
            if not len(i) and not close_others.any():
                break
            bad = (close_others & (to_others < _gaps(now, others))).any(axis=1)
            bad[i[gap < np.hypot(*(now[i] - new[j]).T)]] = True  # i's own step brought it there
            bad[j[gap < np.hypot(*(now[j] - new[i]).T)]] = True
            bad &= (vel != 0).any(axis=1)
            if not bad.any():
                break
            vel[bad] = 0.0
            self.summary.held += int(bad.sum())
        summary = self.summary
        if n >= 2:
            summary.min_agent_distance_m = min(summary.min_agent_distance_m, _nearest_gap(tree, new))
        if len(others):
            summary.min_replayed_distance_m = min(summary.min_replayed_distance_m, float(to_others.min()))
        return vel

    def _record(self, frame: int) -> None:
        """Log everyone's position at ``frame``."""
        if len(self._active):
            self._log_ids.append(list(self._active.ids))
            self._log_pos.append(self._active.pos.copy())

    def _finish(self, frame: int) -> None:
        """Remove agents that reached their goal or walked for ``timeout_s``."""
        active = self._active
        arrived = np.hypot(*(active.pos - active.goal).T) <= self.spec.goal_radius_m
        expired = frame - active.spawned >= self.spec.timeout_frames
        ended = arrived | expired
        if not ended.any():
            return
        for k in np.flatnonzero(ended):
            outcome = GOAL if arrived[k] else TIMEOUT
            self._ends[active.ids[k]] = (int(active.lane[k]), int(active.spawned[k]), outcome)
            self.summary.reached_goal += outcome == GOAL
            self.summary.timed_out += outcome == TIMEOUT
        active.keep(~ended)

    def _records(self) -> list[AgentRecord]:
        """Regroup the per-frame log into one record per agent, lanes laid end to end in time."""
        if not self._log_ids:
            return []
        ids = np.concatenate([np.asarray(i, np.int64) for i in self._log_ids])
        pos = np.concatenate(self._log_pos)
        order = np.argsort(ids, kind="stable")  # stable: each agent's positions stay in time order
        ids, pos = ids[order], pos[order]
        cuts = np.flatnonzero(np.diff(ids)) + 1
        chunks = {int(c[0]): p for c, p in zip(np.split(ids, cuts), np.split(pos, cuts))}
        lane_end = np.full(self.lanes, self.first_frame - 1)
        for ped_id, (lane, spawned, _) in self._ends.items():
            lane_end[lane] = max(lane_end[lane], spawned + len(chunks[ped_id]) - 1)
        shift = np.concatenate([[0], np.cumsum(lane_end - self.first_frame + 1)[:-1]])
        records = []
        for ped_id in sorted(self._ends, key=lambda i: (self._ends[i][0], i)):
            lane, spawned, outcome = self._ends[ped_id]
            path, speed = self._paths[ped_id]
            frames = spawned + shift[lane] + np.arange(len(chunks[ped_id]), dtype=np.int64)
            records.append(AgentRecord(len(records), frames, chunks[ped_id], path[-1].copy(), path, speed, outcome))
        return records
