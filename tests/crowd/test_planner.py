"""Grid planner: paths keep the clearance, start/goal sampling, clear errors, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from common.errors import FactoryError
from crowd.planner import GridPlanner, PathFollower, PlanningError

BOUNDS = (-5.0, 5.0, -4.0, 4.0)
WALL = np.array([[-0.1, -2.0], [0.1, -2.0], [0.1, 2.0], [-0.1, 2.0]])  # 0.2 m x 4 m
BENCH = np.array([[2.0, 1.0], [2.0, 1.5], [3.5, 1.5], [3.5, 1.0]])  # 1.5 m x 0.5 m
POST = np.array([[-3.0, -2.5]])  # a single point (a pole)
CLEARANCE_M = 0.3  # agent radius 0.2 m + 0.1 m margin


@pytest.fixture(scope="module")
def planner() -> GridPlanner:
    return GridPlanner([WALL, BENCH, POST], BOUNDS, clearance_m=CLEARANCE_M, resolution_m=0.1)


def obstacle_union() -> shapely.Geometry:
    return shapely.union_all([shapely.Polygon(WALL), shapely.Polygon(BENCH), shapely.Point(POST[0])])


def inner_bounds(margin_m: float) -> shapely.Geometry:
    xmin, xmax, ymin, ymax = BOUNDS
    return shapely.box(xmin + margin_m, ymin + margin_m, xmax - margin_m, ymax - margin_m)


def test_every_free_cell_keeps_the_clearance_and_blocked_cells_are_near_obstacles(planner: GridPlanner) -> None:
    rows, cols = np.nonzero(planner.free)
    centres = planner.cell_centre(rows, cols)
    half = planner.resolution_m / 2
    squares = shapely.box(centres[:, 0] - half, centres[:, 1] - half, centres[:, 0] + half, centres[:, 1] + half)
    assert shapely.distance(obstacle_union(), squares).min() >= CLEARANCE_M
    assert inner_bounds(CLEARANCE_M).covers(shapely.union_all(squares))
    rows, cols = np.nonzero(~planner.free)
    blocked = planner.cell_centre(rows, cols)
    slack = CLEARANCE_M + 2 * planner.resolution_m  # conservative by at most about a cell diagonal
    near = shapely.distance(obstacle_union(), shapely.points(blocked)) < slack
    assert (near | ~inner_bounds(slack).contains(shapely.points(blocked))).all()


def test_path_around_the_wall_keeps_the_clearance_and_is_short(planner: GridPlanner) -> None:
    start, goal = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    path = planner.plan(start, goal)
    assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
    line = shapely.LineString(path)
    assert line.distance(obstacle_union()) >= CLEARANCE_M
    assert 2 < len(path) <= 8, "a few waypoints, not a staircase of cells"
    # Taut reference round the wall end at exactly the clearance (slightly shorter than the true
    # taut path); the conservative grid and 0.1 m cells may cost a few percent.
    end = 2.0 + CLEARANCE_M
    reference = shapely.LineString([start, (-0.1, end), (0.1, end), goal]).length
    assert reference < line.length <= 1.05 * reference
    assert abs(path[:, 1]).max() > 2.0, "it goes round the end of the wall"


def test_random_paths_avoid_inflated_obstacles_and_stay_inside_bounds(planner: GridPlanner) -> None:
    rng = np.random.default_rng(0)
    obstacles, inside = obstacle_union(), inner_bounds(CLEARANCE_M)
    detours = 0
    for _ in range(40):
        start, goal = planner.sample_start_goal(rng, min_distance_m=4.0)
        path = planner.plan(start, goal)
        line = shapely.LineString(path)
        assert line.distance(obstacles) >= CLEARANCE_M
        assert inside.covers(line)
        assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
        detours += len(path) > 2
    assert detours >= 5, "enough paths bend round obstacles for the check to mean something"


def test_sampled_points_are_in_free_space(planner: GridPlanner) -> None:
    rng = np.random.default_rng(1)
    points = np.array([planner.sample_free_point(rng) for _ in range(500)])
    assert shapely.distance(obstacle_union(), shapely.points(points)).min() >= CLEARANCE_M
    assert inner_bounds(CLEARANCE_M).covers(shapely.multipoints(points))
    assert planner.is_free(points).all()
    assert points[:, 0].min() < -3.5 and points[:, 0].max() > 3.5, "spread over the whole scene"


def test_start_goal_pairs_are_far_apart_and_on_the_same_side_of_a_dividing_wall() -> None:
    divider = np.array([[-0.1, -4.0], [0.1, -4.0], [0.1, 4.0], [-0.1, 4.0]])  # splits the scene
    planner = GridPlanner([divider], BOUNDS, clearance_m=CLEARANCE_M, resolution_m=0.1)
    rng = np.random.default_rng(2)
    for _ in range(50):
        start, goal = planner.sample_start_goal(rng, min_distance_m=3.0)
        assert np.hypot(*(goal - start)) >= 3.0
        assert np.sign(start[0]) == np.sign(goal[0])
        assert planner.reachable(start, goal)
        planner.plan(start, goal)


def test_no_path_through_a_dividing_wall_raises() -> None:
    divider = np.array([[0.0, -4.0], [0.0, 4.0]])  # a two-vertex wall across the scene
    planner = GridPlanner([divider], BOUNDS, clearance_m=CLEARANCE_M, resolution_m=0.1)
    assert not planner.reachable((-3.0, 0.0), (3.0, 0.0))
    with pytest.raises(PlanningError, match="no path from"):
        planner.plan((-3.0, 0.0), (3.0, 0.0))


def test_no_free_space_and_points_inside_obstacles_raise(planner: GridPlanner) -> None:
    with pytest.raises(PlanningError, match="no free space"):
        GridPlanner([], (0.0, 1.0, 0.0, 1.0), clearance_m=0.5, resolution_m=0.1)
    with pytest.raises(PlanningError, match="start .* from free space"):
        planner.plan((2.75, 1.25), (-3.0, 0.0))  # middle of the bench
    with pytest.raises(PlanningError, match="no start/goal pair 50.0 m apart"):
        planner.sample_start_goal(np.random.default_rng(0), min_distance_m=50.0, max_tries=3)
    assert issubclass(PlanningError, FactoryError), "entry points report it as one line"


def test_start_in_the_inflated_margin_is_snapped(planner: GridPlanner) -> None:
    start = np.array([-0.35, 0.0])  # 0.25 m from the wall: inside the 0.3 m clearance
    assert not planner.is_free(start[None])[0]
    path = planner.plan(start, (-3.0, 0.0))
    assert np.array_equal(path[0], start)
    assert shapely.LineString(path[1:]).distance(obstacle_union()) >= CLEARANCE_M


def test_same_seed_same_samples_and_paths(planner: GridPlanner) -> None:
    def draw(seed: int) -> list[np.ndarray]:
        rng = np.random.default_rng(seed)
        return [planner.plan(*planner.sample_start_goal(rng, 4.0)) for _ in range(5)]

    a, b, c = draw(5), draw(5), draw(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, c))


def test_path_follower_advances_through_reached_waypoints() -> None:
    follower = PathFollower(np.array([[0.0, 0.0], [1.0, 0.0], [1.2, 0.0], [2.0, 1.0]]), reach_radius_m=0.3)
    assert follower.next_index((0.0, 0.0), 1) == 1
    assert follower.next_index((0.75, 0.1), 1) == 2
    assert follower.next_index((1.1, 0.0), 1) == 3, "several waypoints at once"
    assert follower.next_index((2.0, 1.0), 3) == 3, "the last waypoint stays the target"


def exact_traversal_visible(planner: GridPlanner, a: np.ndarray, b: np.ndarray) -> bool:
    """Reference line of sight: every cell the open segment passes through is free."""
    res, (xmin, _, ymin, _) = planner.resolution_m, planner.bounds_m
    u0, v0 = (a - [xmin, ymin]) / res
    du, dv = (b - [xmin, ymin]) / res - [u0, v0]
    cuts = [np.array([0.0, 1.0])]
    for start, delta in ((u0, du), (v0, dv)):
        if delta != 0.0:
            low, high = sorted((start, start + delta))
            cuts.append((np.arange(np.ceil(low), np.floor(high) + 1) - start) / delta)
    t = np.unique(np.clip(np.concatenate(cuts), 0.0, 1.0))
    mid = np.concatenate([[0.0], 0.5 * (t[:-1] + t[1:])[np.diff(t) > 1e-9]])
    col, row = np.floor(u0 + mid * du).astype(int), np.floor(v0 + mid * dv).astype(int)
    h, w = planner.shape
    if (row < 0).any() or (row >= h).any() or (col < 0).any() or (col >= w).any():
        return False
    return bool(planner.free[row, col].all())


def test_line_of_sight_never_crosses_a_blocked_cell_and_agrees_with_cell_traversal(planner: GridPlanner) -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-5.5, 5.5, (4000, 2)), rng.uniform(-5.5, 5.5, (4000, 2))
    b[:500] = a[:500] + rng.uniform(-0.3, 0.3, (500, 2))  # short ones, some inside one cell
    b[500:520] = a[500:520]  # points
    seen = planner.visible_many(a, b)
    reference = np.array([exact_traversal_visible(planner, p, q) for p, q in zip(a, b)])
    assert not (seen & ~reference).any(), "never more permissive than the exact traversal"
    assert (seen == reference).mean() > 0.995 and seen.sum() > 500  # only grazing segments differ
    assert [planner.visible(p, q) for p, q in zip(a[:50], b[:50])] == seen[:50].tolist()
    lines = shapely.linestrings(np.stack([a[seen], b[seen]], axis=1))
    assert shapely.distance(obstacle_union(), lines).min() >= CLEARANCE_M
    assert inner_bounds(CLEARANCE_M).covers(shapely.union_all(lines))


def test_bounded_bidirectional_search_finds_shortest_grid_paths(planner: GridPlanner) -> None:
    from scipy.sparse.csgraph import dijkstra

    rng, w = np.random.default_rng(5), planner.shape[1]
    free = np.flatnonzero(planner.free.ravel())
    for start, goal in rng.choice(free, (60, 2)):
        if planner._labels.ravel()[start] != planner._labels.ravel()[goal]:
            continue
        cells = planner._shortest_cells(int(start), int(goal))
        assert cells[0] == start and cells[-1] == goal and planner.free.ravel()[cells].all()
        steps = np.abs(np.diff(np.array(np.divmod(cells, w)), axis=1))
        assert steps.max() <= 1, "8-connected moves"
        length = np.hypot(*steps).sum()
        assert length == pytest.approx(dijkstra(planner._graph, indices=int(start))[goal], abs=1e-9)
