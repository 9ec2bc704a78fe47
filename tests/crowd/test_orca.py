"""ORCA: collision-free crossings, walls that are never entered, speed limits, determinism."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely

import crowd.obstacles as obstacles_module
from common.errors import ConfigError
from crowd.obstacles import ObstacleSegments, drop_covered, obstacle_lines, uncovered
from crowd.orca import (
    OrcaParams,
    OrcaSimulator,
    _agent_lines,
    _linear_program,
    _linear_program2,
    preferred_velocities,
)
from crowd.planner import GridPlanner, PathFollower

DT_S = 0.1  # the factory's 10 Hz
RADIUS_M = OrcaParams().radius_m
WALL = np.array([[-0.1, -2.0], [0.1, -2.0], [0.1, 2.0], [-0.1, 2.0]])  # 0.2 m x 4 m, CCW
BENCH = np.array([[2.0, 1.0], [2.0, 1.5], [3.5, 1.5], [3.5, 1.0]])  # 1.5 m x 0.5 m, clockwise


def simulate(
    sim: OrcaSimulator, start: np.ndarray, goal: np.ndarray, steps: int, speed_mps: float = 1.3
) -> np.ndarray:
    """(steps + 1, N, 2) positions of agents walking straight at their goals under ORCA."""
    pos, vel = np.array(start, float), np.zeros_like(start, dtype=float)
    track = [pos]
    for _ in range(steps):
        pref = preferred_velocities(pos, goal, speed_mps, DT_S)
        vel = sim.step_velocities(pos, vel, pref, None, DT_S)
        pos = pos + vel * DT_S
        track.append(pos)
    return np.array(track)


def min_pair_distance(track: np.ndarray) -> float:
    """Smallest centre-to-centre distance between any two agents over all steps."""
    gaps = np.linalg.norm(track[:, :, None] - track[:, None, :], axis=-1)
    n = track.shape[1]
    return float(gaps[:, ~np.eye(n, dtype=bool)].min())


def test_two_agents_head_on_swap_without_collision() -> None:
    start = np.array([[-3.0, 0.0], [3.0, 0.0]])
    track = simulate(OrcaSimulator(), start, start[::-1], steps=100)
    assert np.allclose(track[-1], start[::-1], atol=0.05), "both agents reach the other's start"
    assert min_pair_distance(track) >= 2 * RADIUS_M - 0.01
    assert np.abs(track[:, :, 1]).max() > 0.1, "they sidestep, they do not pass through each other"


def test_four_agents_crossing_at_a_point() -> None:
    # A few centimetres off perfect symmetry: the exactly symmetric four-way crossing is a known
    # ORCA deadlock (the optimum sits on a vertex of mirror-image constraints), RVO2 included.
    start = np.array([[-4.0, 0.02], [4.0, -0.03], [0.01, -4.0], [-0.02, 4.0]])
    goal = -start
    track = simulate(OrcaSimulator(), start, goal, steps=150)
    assert np.linalg.norm(track[-1] - goal, axis=1).max() < 0.05
    assert min_pair_distance(track) >= 2 * RADIUS_M - 0.01


def test_dense_jam_never_exceeds_the_speed_limits() -> None:
    # Everybody heads for the antipode: a jam where the LP is often infeasible (3D fallback).
    rng = np.random.default_rng(3)
    n = 24
    pos = rng.uniform(-4, 4, (n, 2))
    while min_pair_distance(pos[None]) < 2 * RADIUS_M + 0.05:  # start without overlaps
        pos = rng.uniform(-4, 4, (n, 2))
    goal = -pos
    vmax = rng.uniform(0.5, 2.0, n)
    sim = OrcaSimulator(obstacles=[BENCH])
    vel, worst_ratio = np.zeros((n, 2)), 0.0
    for _ in range(150):
        pref = preferred_velocities(pos, goal, 3.0)  # wants more than allowed on purpose
        vel = sim.step_velocities(pos, vel, pref, vmax, DT_S)
        worst_ratio = max(worst_ratio, float((np.hypot(*vel.T) / vmax).max()))
        pos = pos + vel * DT_S
    assert worst_ratio <= 1.0 + 1e-12
    assert worst_ratio > 0.99, "the limit is reached, so the test checks something"


def test_velocities_admitted_by_two_agents_lines_never_collide_within_the_horizon() -> None:
    """ORCA's guarantee: if A and B pick velocities from their half-planes, they do not collide
    within time_horizon_s."""
    rng = np.random.default_rng(1)
    params, checked = OrcaParams(), 0
    for _ in range(300):
        pos, vel = rng.uniform(-3, 3, (2, 2)), rng.uniform(-1.5, 1.5, (2, 2))
        if np.hypot(*(pos[1] - pos[0])) <= 2 * RADIUS_M:
            continue
        lines = _agent_lines(pos, vel, np.full(2, RADIUS_M), np.ones(2, bool), np.arange(2), params, DT_S)
        picks = []
        for row in range(2):
            v = rng.uniform(-2, 2, (400, 2))
            ok = lines.dx[row] * (lines.py[row] - v[:, 1]) - lines.dy[row] * (lines.px[row] - v[:, 0]) <= 0
            picks.append(v[ok])
        m = min(len(picks[0]), len(picks[1]))
        rel_p, rel_v = pos[1] - pos[0], picks[1][:m] - picks[0][:m]
        t = np.clip(-(rel_v @ rel_p) / np.maximum((rel_v**2).sum(1), 1e-12), 0, params.time_horizon_s)
        assert np.hypot(*(rel_p + t[:, None] * rel_v).T).min() >= 2 * RADIUS_M - 1e-9
        checked += m
    assert checked > 10_000


def test_agent_lines_move_the_relative_velocity_by_the_smallest_step_out_of_the_obstacle() -> None:
    """``u`` (twice the line's offset from the velocity) is the shortest way from the relative
    velocity to the boundary of the truncated velocity obstacle, which is sampled densely here."""
    rng = np.random.default_rng(5)
    params, comb_r, checked = OrcaParams(), 2 * RADIUS_M, 0
    inv_tau = 1.0 / params.time_horizon_s
    for _ in range(60):
        pos, vel = rng.uniform(-3, 3, (2, 2)), rng.uniform(-1.5, 1.5, (2, 2))
        rel_p, rel_v = pos[1] - pos[0], vel[0] - vel[1]
        dist = np.hypot(*rel_p)
        if dist <= comb_r + 0.05:
            continue
        lines = _agent_lines(pos, vel, np.full(2, RADIUS_M), np.ones(2, bool), np.arange(2), params, DT_S)
        u = 2 * (np.array([lines.px[0], lines.py[0]]) - vel[0])
        # Boundary: the cut-off arc facing the origin and the two legs tangent to the disc.
        theta = np.linspace(0, 2 * np.pi, 20_000)
        arc = inv_tau * rel_p + inv_tau * comb_r * np.column_stack([np.cos(theta), np.sin(theta)])
        arc = arc[arc @ rel_p <= inv_tau * (dist**2 - comb_r**2)]  # the side facing the origin
        half_angle, axis = np.arcsin(comb_r / dist), np.arctan2(rel_p[1], rel_p[0])
        reach = np.linspace(inv_tau * np.sqrt(dist**2 - comb_r**2), 20.0, 40_000)
        legs = [reach[:, None] * [np.cos(axis + s * half_angle), np.sin(axis + s * half_angle)] for s in (-1, 1)]
        boundary = np.concatenate([arc, *legs])
        nearest = boundary[np.argmin(np.hypot(*(boundary - rel_v).T))]
        assert np.hypot(*(rel_v + u - nearest)) < 2e-3
        checked += 1
    assert checked > 40


def test_an_edge_hidden_behind_an_earlier_obstacle_line_is_dropped() -> None:
    # First line: velocities with vy > 1 are excluded. A later edge whose (scaled) ends both lie
    # at least the margin beyond it adds nothing; one closer than the margin is kept.
    first = [0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    hidden = [0.5, 2.0, -1.0, 0.0, 0.0, 1.2, 1.0, 1.5]
    near = [0.5, 2.0, -1.0, 0.0, 0.0, 1.05, 1.0, 1.5]
    assert len(drop_covered([first, hidden], margin=0.1)) == 1
    assert len(drop_covered([first, near], margin=0.1)) == 2


@pytest.mark.parametrize(
    ("polygon", "area"),
    [
        (np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]]), (-3, 5)),
        (np.array([[0, 0], [2, 0.5]]), (-3, 5)),
        (np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3.0]]), (-1, 4)),  # a non-convex vertex
        (np.array([[0, 0], [4, 0], [4, 3], [3, 3], [3, 1], [1, 1], [1, 3], [0, 3.0]]), (0.8, 3.2)),  # in the U
        (np.array([[0, 0], [1, 1.5], [2, 0.0]]), (-3, 5)),  # clockwise triangle
    ],
    ids=["box", "wall", "l_shape", "u_pocket", "triangle"],
)
def test_velocities_admitted_by_obstacle_lines_never_hit_the_obstacle_within_the_horizon(
    polygon: np.ndarray, area: tuple[float, float]
) -> None:
    rng = np.random.default_rng(2)
    params, vmax = OrcaParams(), 2.0
    segs = ObstacleSegments.from_polygons([polygon])
    shape = shapely.LineString(polygon) if len(polygon) == 2 else shapely.Polygon(polygon)
    margin, checked = RADIUS_M / params.time_horizon_obst_s, 0
    for _ in range(150):
        pos, vel = rng.uniform(*area, 2), rng.uniform(-1.5, 1.5, 2)
        if shape.distance(shapely.Point(pos)) <= RADIUS_M or shape.contains(shapely.Point(pos)):
            continue
        reach = np.array([params.time_horizon_obst_s * vmax + RADIUS_M])
        tau = params.time_horizon_obst_s
        lines = obstacle_lines(segs, pos[None], vel[None], np.array([RADIUS_M]), reach, tau)
        v = rng.uniform(-vmax, vmax, (100, 2))
        ok = np.hypot(*v.T) <= vmax
        for px, py, dx, dy in drop_covered(lines.table(), margin):
            ok &= dx * (py - v[:, 1]) - dy * (px - v[:, 0]) <= 0
        ends = pos + v[ok] * tau  # where each admitted velocity leads within the horizon
        moves = shapely.linestrings(np.stack([np.broadcast_to(pos, ends.shape), ends], axis=1))
        assert shapely.distance(shape, moves).min(initial=np.inf) >= RADIUS_M - 1e-6
        checked += int(ok.sum())
    assert checked > 1000


def test_linear_program_finds_the_admissible_velocity_closest_to_the_preferred_one() -> None:
    """Against brute force: the optimum is pref, or on one line, two lines, the circle, or both."""
    rng = np.random.default_rng(4)
    solved = 0
    for _ in range(300):
        k = int(rng.integers(1, 6))
        angle = rng.uniform(0, 2 * np.pi, k)
        points = rng.uniform(-1, 1, (k, 2))
        lines = [(float(x), float(y), float(np.cos(a)), float(np.sin(a))) for (x, y), a in zip(points, angle)]
        pref, radius = rng.uniform(-2.5, 2.5, 2), 2.0
        fail, vx, vy = _linear_program2(lines, radius, float(pref[0]), float(pref[1]), False)
        best = _brute_force_closest(lines, radius, pref)
        if best is None:
            continue
        assert fail == len(lines), "feasible problems are solved"
        assert np.hypot(vx - pref[0], vy - pref[1]) == pytest.approx(np.hypot(*(best - pref)), abs=1e-9)
        solved += 1
    assert solved > 100


def _brute_force_closest(lines: list, radius: float, pref: np.ndarray) -> np.ndarray | None:
    pts, dirs = np.array([ln[:2] for ln in lines]), np.array([ln[2:] for ln in lines])
    cands = [pref, pref * min(1.0, radius / max(np.hypot(*pref), 1e-12))]
    for p, d in zip(pts, dirs):
        cands.append(p + d * np.dot(pref - p, d))  # projection on the line
        b, c = np.dot(p, d), np.dot(p, p) - radius**2  # line meets circle: t^2 + 2bt + c = 0
        if b * b - c >= 0:
            cands += [p + d * (-b + sgn * np.sqrt(b * b - c)) for sgn in (-1, 1)]
    for i, j in itertools.combinations(range(len(lines)), 2):
        den = dirs[i][0] * dirs[j][1] - dirs[i][1] * dirs[j][0]
        if abs(den) > 1e-9:
            t = (dirs[j][0] * (pts[i][1] - pts[j][1]) - dirs[j][1] * (pts[i][0] - pts[j][0])) / den
            cands.append(pts[i] + t * dirs[i])
    cands = np.array(cands)
    ok = np.hypot(*cands.T) <= radius + 1e-9
    for p, d in zip(pts, dirs):
        ok &= d[0] * (p[1] - cands[:, 1]) - d[1] * (p[0] - cands[:, 0]) <= 1e-9
    if not ok.any():
        return None
    cands = cands[ok]
    return cands[np.argmin(np.hypot(*(cands - pref).T))]


@pytest.mark.parametrize("polygon", [WALL, WALL[::-1], WALL[[1, 2]]], ids=["ccw_box", "cw_box", "segment"])
@pytest.mark.parametrize("start_y", [0.0, 1.9, -1.95])
def test_agent_pushed_at_a_wall_never_enters_it(polygon: np.ndarray, start_y: float) -> None:
    start, goal = np.array([[-3.0, start_y]]), np.array([[3.0, start_y]])
    track = simulate(OrcaSimulator(obstacles=[polygon]), start, goal, 80)
    shape = shapely.LineString(polygon) if len(polygon) == 2 else shapely.Polygon(polygon)
    gaps = shapely.distance(shape, shapely.points(track[:, 0]))
    assert gaps.min() >= RADIUS_M - 1e-3
    assert track[-1, 0, 0] < 0, "with no global path the agent stays on its side (or slides off the end)"


def test_agent_routes_around_a_wall_with_planner_and_never_penetrates_it() -> None:
    planner = GridPlanner([WALL, BENCH], (-5.0, 5.0, -4.0, 4.0), clearance_m=RADIUS_M + 0.1, resolution_m=0.1)
    start, goal = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    follower = PathFollower(planner.plan(start, goal), reach_radius_m=0.4)
    assert len(follower.waypoints_m) > 2, "the straight line is blocked"
    sim = OrcaSimulator(obstacles=[WALL, BENCH])
    pos, vel, index, track = start[None].copy(), np.zeros((1, 2)), 1, [start]
    for _ in range(150):
        index = follower.next_index(pos[0], index)
        pref = preferred_velocities(pos, follower.waypoints_m[index][None], 1.3, DT_S)
        vel = sim.step_velocities(pos, vel, pref, None, DT_S)
        pos = pos + vel * DT_S
        track.append(pos[0])
    track = np.array(track)
    assert np.linalg.norm(track[-1] - goal) < 0.05
    walls = shapely.union_all([shapely.Polygon(WALL), shapely.Polygon(BENCH)])
    assert shapely.distance(walls, shapely.points(track)).min() >= RADIUS_M - 1e-3
    crossing = np.flatnonzero(np.diff(np.sign(track[:, 0])))[0]
    assert abs(track[crossing, 1]) > 2.0, "it crosses x = 0 beyond the end of the wall"


def test_enclosing_bounds_keep_agents_inside() -> None:
    bounds = (-2.0, 2.0, -2.0, 2.0)
    sim = OrcaSimulator(obstacles=ObstacleSegments.from_polygons([], bounds_m=bounds))
    track = simulate(sim, np.array([[0.0, 0.0], [0.5, 0.5]]), np.array([[9.0, 0.3], [-9.0, 9.0]]), 60)
    assert np.abs(track).max() <= 2.0 - RADIUS_M + 1e-3
    assert np.abs(track[-1]).max() > 1.7, "they did walk up to the bounds"


def test_non_reactive_agent_keeps_its_velocity_and_is_avoided() -> None:
    sim = OrcaSimulator()
    pos = np.array([[-3.0, 0.0], [3.0, 0.05]])
    replay_vel = np.array([-1.2, 0.0])
    reactive = np.array([True, False])
    vel, track = np.zeros((2, 2)), [pos]
    for _ in range(60):
        pref = np.stack([preferred_velocities(pos[:1], np.array([[3.0, 0.0]]), 1.3, DT_S)[0], replay_vel])
        vel = sim.step_velocities(pos, vel, pref, None, DT_S, reactive_mask=reactive)
        assert np.array_equal(vel[1], replay_vel), "a replayed pedestrian is never steered"
        pos = pos + vel * DT_S
        track.append(pos)
    assert min_pair_distance(np.array(track)) >= 2 * RADIUS_M - 0.01


def test_same_seed_same_velocities_and_seed_matters() -> None:
    start = np.array([[-3.0, 0.0], [3.0, 0.0], [2.0, -3.0]])
    runs = [simulate(OrcaSimulator(obstacles=[BENCH], seed=s), start, -start, 40) for s in (7, 7, 8)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_infeasible_constraints_minimise_the_largest_violation() -> None:
    # vy >= 1 and vy <= -1 cannot both hold: linearProgram3 splits the difference (vy = 0).
    lines = [(0.0, 1.0, 1.0, 0.0), (0.0, -1.0, -1.0, 0.0)]
    vx, vy = _linear_program(lines, 0, 2.0, np.array([1.0, 0.5]))
    assert vy == pytest.approx(0.0, abs=1e-12)
    assert np.hypot(vx, vy) <= 2.0 + 1e-12


def test_infeasible_constraints_give_the_smallest_largest_violation() -> None:
    """linearProgram3 against an LP (scipy HiGHS): minimise t with every line violated by <= t,
    the speed disc replaced by circumscribed / inscribed 256-gons (lower / upper bound)."""
    rng = np.random.default_rng(6)
    radius, sides, solved = 1.5, 256, 0
    theta = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    for _ in range(80):
        k = int(rng.integers(3, 8))
        angle = rng.uniform(0, 2 * np.pi, k)
        # Lines whose admissible sides point away from the origin, so they rarely all overlap.
        normals = np.column_stack([np.cos(angle), np.sin(angle)])
        points = normals * rng.uniform(0.3, 1.2, (k, 1))
        dirs = np.column_stack([normals[:, 1], -normals[:, 0]])  # admissible side = +normal
        lines = [(*p, *d) for p, d in zip(points.tolist(), dirs.tolist())]
        pref = rng.uniform(-1, 1, 2)
        if _linear_program2(lines, radius, *pref, False)[0] == k:
            continue  # feasible after all
        vx, vy = _linear_program(lines, 0, radius, pref)
        worst = max(d[0] * (p[1] - vy) - d[1] * (p[0] - vx) for p, d in zip(points, dirs))
        bounds = [_minimax_violation(points, dirs, radius * s, theta) for s in (1.0, np.cos(np.pi / sides))]
        assert bounds[0] - 1e-9 <= worst <= bounds[1] + 1e-9
        assert np.hypot(vx, vy) <= radius + 1e-12
        solved += 1
    assert solved > 30


def _minimax_violation(points: np.ndarray, dirs: np.ndarray, apothem: float, theta: np.ndarray) -> float:
    from scipy.optimize import linprog

    # Variables (vx, vy, t): dy * vx - dx * vy - t <= dy * px - dx * py; polygon faces <= apothem.
    lines = np.column_stack([dirs[:, 1], -dirs[:, 0], -np.ones(len(dirs))])
    faces = np.column_stack([np.cos(theta), np.sin(theta), np.zeros(len(theta))])
    rhs = np.concatenate([dirs[:, 1] * points[:, 0] - dirs[:, 0] * points[:, 1], np.full(len(theta), apothem)])
    res = linprog([0, 0, 1], A_ub=np.vstack([lines, faces]), b_ub=rhs, bounds=[(None, None)] * 3)
    assert res.success
    return float(res.fun)


def test_lookup_grid_and_all_pairs_obstacle_neighbours_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(0)
    polys = [WALL, BENCH, WALL[[0, 2]] + [3.0, -1.0], np.array([[-4, -3], [-2, -3], [-3, -2.0]])]
    segs = ObstacleSegments.from_polygons(polys, bounds_m=(-5, 5, -4, 4))
    pos, vel = rng.uniform(-4.5, 4.5, (40, 2)), rng.normal(size=(40, 2))
    args = (segs, pos, vel, np.full(40, RADIUS_M), np.full(40, 2.5), 2.0)
    results = []
    for pairs in (10**9, 0):
        monkeypatch.setattr(obstacles_module, "BRUTE_FORCE_PAIRS", pairs)
        results.append(obstacle_lines(*args))
    assert len(results[0].rows) > 40
    for name in ("rows", "px", "py", "dx", "dy", "ends"):
        assert np.array_equal(getattr(results[0], name), getattr(results[1], name)), name


def test_bad_parameters_and_polygons_are_rejected() -> None:
    with pytest.raises(ConfigError, match="orca.time_horizon_s"):
        OrcaParams(time_horizon_s=0.0)
    with pytest.raises(ValueError, match="polygon 1"):
        ObstacleSegments.from_polygons([WALL, np.zeros((3, 3))])
    with pytest.raises(ValueError, match="fewer than 2 distinct"):
        ObstacleSegments.from_polygons([np.array([[1.0, 1.0], [1.0, 1.0]])])


def test_covered_lines_are_dropped_for_all_agents_at_once_as_one_by_one() -> None:
    rng = np.random.default_rng(6)
    polys = [WALL, BENCH, WALL[[0, 2]] + [3.0, -1.0], np.array([[-4, -3], [-2, -3], [-3, -2.0]])]
    segs = ObstacleSegments.from_polygons(polys, bounds_m=(-5, 5, -4, 4))
    n = 300
    pos, vel = rng.uniform(-4.5, 4.5, (n, 2)), rng.normal(size=(n, 2))
    margins = rng.uniform(0.05, 0.3, n)
    lines = obstacle_lines(segs, pos, vel, np.full(n, RADIUS_M), np.full(n, 4.6), 2.0)
    keep = uncovered(lines, margins)
    table = lines.table()
    dropped = 0
    for row in range(n):
        mine = np.flatnonzero(lines.rows == row)
        expected = drop_covered([table[i] for i in mine], float(margins[row]))
        assert [tuple(table[i][:4]) for i in mine[keep[mine]]] == expected
        dropped += len(mine) - len(expected)
    assert dropped > 20, "some lines are covered, so the check means something"


def test_groups_ignore_each_other_and_share_the_obstacles() -> None:
    params = OrcaParams(symmetry_noise_mps=0.0)
    start = np.array([[-3.0, 0.05], [3.0, -0.05], [-2.0, 1.0]])
    goal = np.array([[3.0, 0.0], [-3.0, 0.0], [4.0, 1.0]])
    pos, vel = np.array(start), np.zeros_like(start)
    # Group 1 holds a copy of agent 0 exactly where agent 1 is: no effect on either group.
    both_pos = np.vstack([pos, pos[:1] + [6.0, -0.1]])
    alone = OrcaSimulator(params, [BENCH])
    grouped = OrcaSimulator(params, [BENCH])
    deflected = 0
    for _ in range(30):
        pref = preferred_velocities(pos, goal, 1.3, DT_S)
        v_alone = alone.step_velocities(pos, vel, pref, None, DT_S)
        both_pref = np.vstack([pref, [[-1.3, 0.0]]])
        v_both = grouped.step_velocities(both_pos, np.vstack([vel, [[0.0, 0.0]]]), both_pref, None, DT_S,
                                         groups=[0, 0, 0, 1])  # fmt: skip
        np.testing.assert_array_equal(v_both[:3], v_alone)
        np.testing.assert_array_equal(v_both[3], [-1.3, 0.0])  # walks through group 0 undisturbed
        deflected += np.hypot(*(v_alone - pref).T).max() > 0.1
        pos, vel = pos + v_alone * DT_S, v_alone
        both_pos = np.vstack([pos, both_pos[3:] + v_both[3:] * DT_S])
    assert deflected > 10, "group 0 does avoid its own members"


def test_reactive_share_sets_how_much_of_an_avoidance_each_agent_takes() -> None:
    # Two agents head-on and a few centimetres off axis, as they start to avoid: with the whole of each
    # avoidance (1.0) each sidesteps about twice as fast as with ORCA's half (0.5), and the first step
    # against a non-reactive neighbour is the 1.0 step whatever the share.
    pos = np.array([[-1.5, 0.0], [1.5, 0.05]])
    vel = np.array([[1.3, 0.0], [-1.3, 0.0]])

    def lateral(share: float, reactive: list[bool]) -> float:
        sim = OrcaSimulator(OrcaParams(symmetry_noise_mps=0.0, reactive_share=share))
        return float(abs(sim.step_velocities(pos, vel, vel, None, DT_S, reactive_mask=reactive)[0, 1]))

    half, whole = lateral(0.5, [True, True]), lateral(1.0, [True, True])
    assert half > 0.01 and whole == pytest.approx(2 * half, rel=0.05)
    assert lateral(0.5, [True, False]) == pytest.approx(whole, rel=1e-6)
    with pytest.raises(ConfigError, match="orca.reactive_share"):
        OrcaParams(reactive_share=1.5)
    with pytest.raises(ConfigError, match="orca.reactive_share"):
        OrcaParams(reactive_share=0.0)
