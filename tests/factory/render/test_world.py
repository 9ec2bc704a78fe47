"""The PyBullet world: map loading, the human pool, first-person depth, and the fast path vs naive
rendering (real PyBullet)."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from common.errors import InputFileError
from factory.render.camera import CameraSpec
from factory.render.humans import JOINT_NAMES, HumansConfig
from factory.render.world import HumanPose, RenderOptions, World

CAM = CameraSpec()
MAX_M = np.float32(CAM.max_range_m)


Vec3 = tuple[float, float, float]


def box_urdf(tmp_path: Path, name: str, half_extents_m: Vec3, centre_m: Vec3) -> Path:
    """A one-link static box URDF (a stand-in for factory.scene.map_urdf's output)."""
    size = " ".join(f"{2 * h:g}" for h in half_extents_m)
    xyz = " ".join(f"{c:g}" for c in centre_m)
    geometry = f'<origin xyz="{xyz}"/><geometry><box size="{size}"/></geometry>'
    text = (
        f'<?xml version="1.0"?><robot name="{name}"><link name="base">'
        f'<visual>{geometry}<material name="grey"><color rgba="0.7 0.7 0.7 1"/></material></visual>'
        f"<collision>{geometry}</collision></link></robot>"
    )
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


def wall_ahead(tmp_path: Path, distance_m: float) -> Path:
    """A wall facing a camera at the origin looking along +x, its face at ``distance_m``."""
    return box_urdf(tmp_path, f"wall_{distance_m:g}", (0.05, 30.0, 30.0), (distance_m + 0.05, 0.0, 0.0))


def ground(tmp_path: Path) -> Path:
    return box_urdf(tmp_path, "ground", (30.0, 30.0, 0.05), (0.0, 0.0, -0.05))


@pytest.fixture()
def make_world(tmp_path: Path) -> Iterator:
    worlds: list[World] = []

    def make(**kwargs) -> World:
        kwargs.setdefault("cache_root", tmp_path / "cache")
        world = World(CAM, HumansConfig(), **kwargs)
        worlds.append(world)
        return world

    yield make
    for world in worlds:
        world.close()


def random_crowd(rng: np.random.Generator, n: int, spread_m: float = 8.0) -> dict[int, HumanPose]:
    xy = rng.uniform(-spread_m, spread_m, size=(n, 2))
    heading, phase = rng.uniform(-math.pi, math.pi, n), rng.uniform(0, 2 * math.pi, n)
    return {i: HumanPose(xy[i, 0], xy[i, 1], heading[i], phase[i], walking=bool(i % 3)) for i in range(n)}


def joint_values(world: World, key: int) -> list[float]:
    body = world.body_id(key)
    cid = world.client_id
    count = pb.getNumJoints(body, physicsClientId=cid)
    names = [pb.getJointInfo(body, j, physicsClientId=cid)[1].decode() for j in range(count)]
    return [pb.getJointState(body, names.index(n), physicsClientId=cid)[0] for n in JOINT_NAMES]


@pytest.mark.parametrize("options", [RenderOptions(), RenderOptions.naive()], ids=["fast", "naive"])
@pytest.mark.parametrize("distance_m", [1.0, 2.5, 5.0])
def test_wall_at_known_distance(make_world, tmp_path: Path, distance_m: float, options: RenderOptions) -> None:
    world = make_world(map_urdfs=[wall_ahead(tmp_path, distance_m)], options=options)
    depth = world.render_depth_m_at(0.0, 0.0, 0.0)
    assert depth.shape == (CAM.height_px, CAM.width_px) and depth.dtype == np.float32
    # Above the horizon only the wall is seen (below it the nearer ground wins the min).
    upper = depth[: CAM.height_px // 2]
    assert np.abs(upper[upper < MAX_M] - distance_m).max() < 0.01
    assert (upper < MAX_M).mean() > 0.9


def test_empty_world_is_ground_and_max_range(make_world) -> None:
    world = make_world()
    depth = world.render_depth_m_at(1.0, 2.0, 0.3)
    np.testing.assert_array_equal(depth, CAM.ground_depth_m())
    assert np.all(depth[: CAM.height_px // 2] == MAX_M)


def test_ground_body_is_hidden_and_replaced_by_the_analytic_ground(make_world, tmp_path: Path) -> None:
    analytic = make_world(ground_urdf=ground(tmp_path)).render_depth_m_at(0.5, 0.5, 1.0)
    np.testing.assert_array_equal(analytic, CAM.ground_depth_m())  # the slab was not rasterised
    rasterising = make_world(ground_urdf=ground(tmp_path), options=RenderOptions(analytic_ground=False))
    rasterised = rasterising.render_depth_m_at(0.5, 0.5, 1.0)
    assert np.abs(rasterised - analytic).max() < 0.01  # documented bound: 1 cm


def test_own_body_is_hidden_and_others_are_seen(make_world, tmp_path: Path) -> None:
    world = make_world(map_urdfs=[wall_ahead(tmp_path, 5.0)], max_humans=2)
    world.set_humans({"me": HumanPose(0.0, 0.0, 0.0, 0.7, True)})
    mid_row, mid_col = CAM.height_px // 2, CAM.width_px // 2
    centre = world.render_depth_m("me")[: mid_row + 1, mid_col - 5 : mid_col + 5]
    assert np.abs(centre - 5.0).max() < 0.01  # the camera sits inside its own head and sees past it

    world.set_humans({"me": HumanPose(0.0, 0.0, 0.0), "you": HumanPose(3.0, 0.0, math.pi)})
    depth = world.render_depth_m("me")
    # "you" faces "me" 3 m ahead: its head (half-depth 0.055 h) at eye level is ~3.5 px wide,
    # its trunk (half-depth 0.06 h) ~7 px wide around 1.2 m high (8 rows below the centre).
    head = depth[mid_row - 2, mid_col - 1 : mid_col + 2]
    trunk = depth[mid_row + 6 : mid_row + 12, mid_col - 2 : mid_col + 3]
    assert np.abs(head - (3.0 - 0.055 * 1.75)).max() < 0.02
    assert np.abs(trunk - (3.0 - 0.06 * 1.75)).max() < 0.02
    # From 2 m in front of "you", looking back at it, hiding it shows the wall behind instead.
    seen = world.render_depth_m_at(5.0, 0.0, math.pi)
    hidden = world.render_depth_m_at(5.0, 0.0, math.pi, hide_key="you")
    assert seen[mid_row, mid_col] == pytest.approx(2.0 - 0.055 * 1.75, abs=0.02)  # "you"
    assert hidden[mid_row, mid_col] == pytest.approx(5.0 - 0.055 * 1.75, abs=0.02)  # "me", behind it
    assert np.count_nonzero(seen < hidden) > 200


def test_joints_move_while_walking_and_not_while_standing(make_world) -> None:
    world = make_world(max_humans=2)
    world.set_humans({1: HumanPose(0.0, 0.0, 0.0, 0.0, True), 2: HumanPose(2.0, 0.0, 0.0, 0.0, False)})
    walker0, stander0 = joint_values(world, 1), joint_values(world, 2)
    world.set_humans({1: HumanPose(0.5, 0.0, 0.0, 2.2, True), 2: HumanPose(2.0, 0.0, 0.0, 2.2, False)})
    walker1, stander1 = joint_values(world, 1), joint_values(world, 2)
    assert np.abs(np.subtract(walker1, walker0)).max() > 0.2
    assert stander0 == stander1 == [0.0] * len(JOINT_NAMES)


def test_slots_are_reused_deterministically(make_world, tmp_path: Path) -> None:
    world = make_world(map_urdfs=[wall_ahead(tmp_path, 6.0)], max_humans=3)
    world.set_humans({"a": HumanPose(2, 0, 0), "b": HumanPose(3, 1, 0), "c": HumanPose(3, -1, 0)})
    ids = {k: world.body_id(k) for k in "abc"}
    assert ids["a"] < ids["b"] < ids["c"]
    world.set_humans({"c": HumanPose(3, -1, 0), "d": HumanPose(4, 0, 0)})
    assert world.body_id("d") == ids["a"] and world.body_id("c") == ids["c"]  # lowest free slot
    with pytest.raises(KeyError):
        world.body_id("a")
    # "a" and "b" are gone from the image: nothing closer than "d" at 4 m on the optical axis.
    centre = world.render_depth_m_at(0.0, 0.0, 0.0)[: CAM.height_px // 2, CAM.width_px // 2]
    assert centre.min() > 3.8


def test_pool_grows_beyond_max_humans(make_world, caplog: pytest.LogCaptureFixture) -> None:
    world = make_world(max_humans=1)
    with caplog.at_level(logging.WARNING, logger="factory.render.human_pool"):
        world.set_humans({k: HumanPose(2.0, float(k), 0.0) for k in range(3)})
    assert "pool grown" in caplog.text
    assert len({world.body_id(k) for k in range(3)}) == 3


SLOW_PATH = RenderOptions(cull=False, crop=False, lazy_poses=False)  # analytic map and ground only


@pytest.mark.parametrize(
    "options",
    [RenderOptions(crop=False, lazy_poses=False), RenderOptions(crop=False), RenderOptions()],
    ids=["cull", "cull+lazy", "cull+lazy+crop"],
)
def test_fast_path_sees_what_the_slow_path_sees(make_world, tmp_path: Path, options: RenderOptions) -> None:
    rng = np.random.default_rng(7)
    maps = [box_urdf(tmp_path, "pillar", (0.3, 0.3, 1.0), (1.0, 2.0, 1.0))]
    fast = make_world(map_urdfs=maps, max_humans=30, options=options)
    slow = make_world(map_urdfs=maps, max_humans=30, options=SLOW_PATH)
    diffs = []
    for step in range(2):
        crowd = random_crowd(rng, 30 - 10 * step)
        fast.set_humans(crowd)
        slow.set_humans(crowd)
        for key in list(crowd)[:8]:
            diffs.append(np.abs(fast.render_depth_m(key) - slow.render_depth_m(key)))
        for x, y, heading in rng.uniform((-6, -6, -math.pi), (6, 6, math.pi), size=(8, 3)):
            view = (float(x), float(y), float(heading))
            diffs.append(np.abs(fast.render_depth_m_at(*view) - slow.render_depth_m_at(*view)))
    diff = np.stack(diffs)
    if options.crop:
        # Cropped windows: z-buffer rounding differs by <= 2 float32 ulp (< 0.2 mm at 7 m) and,
        # rarely, a silhouette pixel flips.
        assert (diff > 0.001).mean() <= 1e-4
        assert fast.stats.raster_px < 0.5 * slow.stats.raster_px  # it really rendered less
    else:
        np.testing.assert_array_equal(diff, 0.0)  # culling and lazy posing change nothing at all
    assert fast.visibility_changes > slow.visibility_changes  # culling really hid bodies
    assert 0.3 < fast.reach_m < 0.8


def test_crop_window_holds_every_pixel_the_bodies_cover(make_world) -> None:
    rng = np.random.default_rng(11)
    cropped = make_world(max_humans=12)
    full = make_world(max_humans=12, options=RenderOptions(crop=False))
    for _ in range(6):
        crowd = random_crowd(rng, 12, spread_m=4.0)
        for world in (cropped, full):
            world.set_humans(crowd)
        for key in list(crowd)[:4]:
            pose = crowd[key]
            call = cropped.prepare_view(pose.x_m, pose.y_m, pose.heading_rad, hide_key=key)
            covered = full.render_depth_m(key) < CAM.ground_depth_m()  # a body in front of the floor
            if call is None:
                assert not covered.any()
                continue
            rows, cols = call.window.slices
            inside = np.zeros_like(covered)
            inside[rows, cols] = True
            assert not (covered & ~inside).any()


def test_view_order_is_a_permutation_and_images_do_not_depend_on_it(make_world) -> None:
    rng = np.random.default_rng(5)
    world = make_world(max_humans=20)
    crowd = random_crowd(rng, 20, spread_m=5.0)
    world.set_humans(crowd)
    viewers = list(crowd)[:8]
    order = world.view_order(viewers)
    assert sorted(order) == sorted(viewers)
    forward = {key: world.render_depth_m(key) for key in order}
    backward = {key: world.render_depth_m(key) for key in reversed(order)}
    for key in viewers:
        np.testing.assert_array_equal(forward[key], backward[key])


def test_lazy_posing_moves_only_bodies_someone_sees(make_world) -> None:
    world = make_world(max_humans=3)
    world.set_humans({"me": HumanPose(0.0, 0.0, 0.0), "ahead": HumanPose(3.0, 0.0, 0.0), "behind": HumanPose(-3.0, 0.0, 0.0)})
    world.render_depth_m("me")
    cid = world.client_id
    slot = world.humans.slot("behind")
    assert pb.getBasePositionAndOrientation(world.humans.bodies[slot], physicsClientId=cid)[0][2] < -50  # still parked
    ahead = world.humans.bodies[world.humans.slot("ahead")]
    assert pb.getBasePositionAndOrientation(ahead, physicsClientId=cid)[0][0] == pytest.approx(3.0)
    assert pb.getBasePositionAndOrientation(world.body_id("behind"), physicsClientId=cid)[0][0] == pytest.approx(-3.0)


def test_views_with_no_human_in_sight_are_not_rasterised(make_world, tmp_path: Path) -> None:
    world = make_world(map_urdfs=[wall_ahead(tmp_path, 4.0)], max_humans=2)
    world.set_humans({"me": HumanPose(0.0, 0.0, 0.0), "behind": HumanPose(-2.0, 0.0, 0.0)})
    depth = world.render_depth_m("me")
    assert world.stats.rasterised == 0 and world.stats.views == 1
    upper = depth[: CAM.height_px // 2]
    assert np.abs(upper - 4.0).max() < 0.01  # the wall, drawn by numpy alone


def test_missing_urdf_is_reported_by_path(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="nowhere.urdf"):
        World(CAM, HumansConfig(), map_urdfs=[tmp_path / "nowhere.urdf"], cache_root=tmp_path)


def test_close_is_idempotent(tmp_path: Path) -> None:
    with World(CAM, HumansConfig(), cache_root=tmp_path) as world:
        assert world.client_id >= 0
    world.close()
    with pytest.raises(RuntimeError):
        _ = world.client_id


def test_fast_factory_frames_match_naive_frames_on_a_real_slice(factory_cfg) -> None:
    """Optimised vs naive rendering of the same real Hotel frames, as the factory encodes them.

    Documented bounds: with the same (analytic) ground, <= 1e-4 of the pixels differ by more
    than 1 cm and the rest by at most 1 mm (silhouette-edge flips and sub-mm rounding); the
    naive factory's rasterised ground slab ends 10 m beyond the map bounds while the camera
    sees 16.9 m sideways at 7 m depth, so there the analytic (infinite) ground reads a depth
    and the slab reads nothing: every other larger difference must be such a pixel.
    """
    from dataclasses import replace

    from common.paths import resolve_data_root
    from factory.run.pipeline import build_population
    from factory.run.render_unit import UnitRenderer, WorldSpec
    from factory.run.units import WorkUnit
    from factory.scene.load import load_scene

    cfg = factory_cfg("+scene=hotel", "camera.width_px=160", "camera.height_px=120")
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    population, recorded, _ = build_population(cfg, scene)
    # 40 frames of the pedestrian with the most company, from its own eyes.
    first = np.array([t.first_frame for t in population])
    last = np.array([t.last_frame for t in population])

    def company(posed) -> int:
        return int(((first <= posed.last_frame) & (last >= posed.first_frame)).sum())

    viewer = max((t for t in recorded if len(t.track) >= 40), key=company)
    unit = WorkUnit(0, (viewer.key,), viewer.first_frame, viewer.first_frame + 39, 40)

    def frames(options: RenderOptions) -> np.ndarray:
        spec = replace(WorldSpec.from_config(cfg, scene.name, scene.map_urdf, scene.ground_urdf, population),
                       options=options)
        renderer = UnitRenderer(spec)
        try:
            out = renderer.render_frames(unit)
        finally:
            renderer.close()
        return np.concatenate([out[k] for k in unit.keys]).astype(np.int32)

    fast = frames(RenderOptions())
    same_ground = np.abs(fast - frames(RenderOptions(cull=False, analytic_static=False, crop=False, lazy_poses=False)))
    assert (same_ground > 10).mean() <= 1e-4
    assert (same_ground > 1).mean() <= 1e-4
    naive = frames(RenderOptions.naive())
    off = np.abs(fast - naive) > 10
    assert np.all(naive[off & (same_ground <= 10)] == 7000)  # only where the ground slab has ended
