"""The human URDF (real PyBullet) and the walking cycle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from common.errors import ConfigError
from factory.render.humans import (
    JOINT_NAMES,
    HumanBody,
    HumansConfig,
    base_height_m,
    build_human_urdf,
    gait_phase_rad,
    walking_joint_angles,
)


def load_body(cid: int, path: Path) -> tuple[int, list[int]]:
    body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
    count = pb.getNumJoints(body, physicsClientId=cid)
    names = [pb.getJointInfo(body, j, physicsClientId=cid)[1].decode() for j in range(count)]
    return body, [names.index(n) for n in JOINT_NAMES]


def body_aabb(cid: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    links = range(-1, pb.getNumJoints(body, physicsClientId=cid))
    boxes = [pb.getAABB(body, link, physicsClientId=cid) for link in links]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def test_urdf_is_cached_by_content(tmp_path: Path) -> None:
    first = build_human_urdf(HumanBody(1.75), tmp_path)
    mtime = first.stat().st_mtime_ns
    again = build_human_urdf(HumanBody(1.75), tmp_path)
    other = build_human_urdf(HumanBody(1.60), tmp_path)
    assert again == first and first.stat().st_mtime_ns == mtime
    assert other != first and other.name.startswith("human_")
    # Nothing else (no temporary file) is left behind.
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([first.name, other.name])


@pytest.mark.parametrize("height_m", [1.75, 1.6])
def test_standing_body_height_and_feet_on_ground(client: int, tmp_path: Path, height_m: float) -> None:
    body, _ = load_body(client, build_human_urdf(HumanBody(height_m), tmp_path))
    assert pb.getNumJoints(body, physicsClientId=client) == len(JOINT_NAMES)
    lo, hi = body_aabb(client, body)
    assert hi[2] == pytest.approx(height_m, abs=0.01)
    assert lo[2] == pytest.approx(0.0, abs=0.01)
    assert 0.35 < hi[1] - lo[1] < 0.6  # shoulder breadth, metres


def test_hip_flexion_swings_the_leg_forward(client: int, tmp_path: Path) -> None:
    # The body faces +x: positive hip angle moves the knee to +x, positive knee angle the shin back.
    body, joints = load_body(client, build_human_urdf(HumanBody(HumansConfig().height_m), tmp_path))
    hip_l, knee_l = joints[JOINT_NAMES.index("hip_l")], joints[JOINT_NAMES.index("knee_l")]
    pb.resetJointState(body, hip_l, 0.5, physicsClientId=client)
    knee_x = pb.getLinkState(body, knee_l, physicsClientId=client)[4][0]  # knee joint frame = shin link frame
    assert knee_x > 0.15
    pb.resetJointState(body, knee_l, 1.0, physicsClientId=client)
    lo, hi = pb.getAABB(body, knee_l, physicsClientId=client)
    assert (lo[0] + hi[0]) / 2 < knee_x  # the bent shin's centre lies behind the knee


def test_gait_phase_advances_with_distance_only() -> None:
    assert gait_phase_rad(0.0, 1.4) == 0.0
    assert gait_phase_rad(0.35, 1.4) == pytest.approx(math.pi / 2)
    assert gait_phase_rad(1.4 + 0.7, 1.4) == pytest.approx(math.pi)
    walked = np.array([2.0, 2.0, 2.0])  # standing: the distance, hence the phase, does not change
    assert np.ptp(gait_phase_rad(walked, 1.4)) == 0.0
    with pytest.raises(ConfigError, match="humans.stride_length_m"):
        gait_phase_rad(1.0, 0.0)


def test_walking_angles_symmetry_and_standing() -> None:
    assert np.all(walking_joint_angles(1.234, 0.0) == 0.0)
    a = walking_joint_angles(0.8, 1.0)
    b = walking_joint_angles(0.8 + math.pi, 1.0)
    i = {name: k for k, name in enumerate(JOINT_NAMES)}
    assert a[i["hip_l"]] == pytest.approx(b[i["hip_r"]]) and a[i["knee_l"]] == pytest.approx(b[i["knee_r"]])
    assert a[i["hip_l"]] > 0 > a[i["shoulder_l"]]  # the left arm swings against the left leg
    assert a[i["hip_r"]] < 0 < a[i["shoulder_r"]]
    assert np.all(np.abs(a) < math.radians(65))
    assert not np.allclose(walking_joint_angles(0.0, 1.0), walking_joint_angles(1.5, 1.0))


def test_walking_legs_touch_the_ground(client: int, tmp_path: Path) -> None:
    body_dims = HumanBody(HumansConfig().height_m)
    body, joints = load_body(client, build_human_urdf(body_dims, tmp_path))
    assert base_height_m(walking_joint_angles(0.3, 0.0), body_dims) == 0.0
    shins = [joints[JOINT_NAMES.index("knee_l")], joints[JOINT_NAMES.index("knee_r")]]
    for phase in np.linspace(0, 2 * math.pi, 12, endpoint=False):
        angles = walking_joint_angles(float(phase), 1.0)
        z = base_height_m(angles, body_dims)
        assert -0.1 < z <= 0.01
        pb.resetBasePositionAndOrientation(body, (0, 0, z), (0, 0, 0, 1), physicsClientId=client)
        for joint, value in zip(joints, angles):
            pb.resetJointState(body, joint, value, physicsClientId=client)
        lowest = min(pb.getAABB(body, s, physicsClientId=client)[0][2] for s in shins)
        assert lowest == pytest.approx(0.0, abs=0.01)  # AABB of a box is its corner span (+1 mm margin)
