"""Low-poly articulated pedestrians: a box-link URDF and a distance-driven walking cycle.

The body is 10 boxes on 9 links (a base carrying the trunk and head boxes, thighs, shins,
upper arms, forearms) joined by 8 revolute joints (hips, knees, shoulders, elbows), all
rotating in the sagittal plane. Boxes are 12 triangles each (120 in all): TinyRenderer spends
~0.4 us per triangle on every visible body, even off-screen, plus ~0.4 us per covered pixel.
Feet are left out (a foot is ~3 px wide at 3 m with the 135 deg camera); the shins reach the
ground.

Frames: the base frame sits on the ground (z = 0) under the pelvis; the body faces +x of the
base frame (the direction of motion), +y is its left. With all joint angles 0 the body stands
upright, the lower ends of the shins at z = 0 and the crown at ``height_m``.

Joint sign convention (radians): positive hip/shoulder = limb swung forward (flexion), positive
knee = shin bent backwards (flexion), positive elbow = forearm bent forwards (flexion).

Proportions are fractions of body height from Drillis & Contini's segment-length table (as
reproduced in Winter, *Biomechanics and Motor Control of Human Movement*, Fig. 4.1).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from common.errors import ConfigError
from common.paths import cache_dir

logger = logging.getLogger(__name__)

# Joint order of every array in this module (and of the URDF's joints).
JOINT_NAMES: Final = (
    "hip_l", "knee_l", "hip_r", "knee_r", "shoulder_l", "elbow_l", "shoulder_r", "elbow_r",
)  # fmt: skip
TWO_PI: Final = 2.0 * math.pi

# Vertical landmarks, fractions of height (Drillis & Contini): knee 0.285, hip joint 0.530,
# shoulder 0.818; the trunk box spans pelvis to shoulders, the head box neck to crown.
_KNEE_Z: Final = 0.285
_HIP_Z: Final = 0.530
_SHOULDER_Z: Final = 0.810
_TRUNK_Z: Final = (0.50, 0.82)
_HEAD_Z: Final = (0.82, 1.00)
# Segment lengths (Drillis & Contini): upper arm 0.186, forearm 0.146 + half the hand 0.108.
_UPPER_ARM_LEN: Final = 0.186
_FOREARM_LEN: Final = 0.20
# Breadths and depths (x, y), fractions of height (hip breadth 0.191, shoulders ~0.26-0.27).
_TRUNK_SIZE: Final = (0.12, 0.18)
_HEAD_SIZE: Final = (0.11, 0.09)
_THIGH_SECTION: Final = 0.08
_SHIN_SECTION: Final = 0.06
_ARM_SECTION: Final = 0.045
_FOREARM_SECTION: Final = 0.04
_HIP_HALF_SPACING: Final = 0.05  # lateral offset of each hip joint
_SHOULDER_HALF_SPACING: Final = 0.1175  # arm centre: trunk half-width + half arm + 0.005 gap
BODY_RGBA: Final = (0.55, 0.55, 0.6, 1.0)  # any opaque colour: only depth is used
_FLEX_FORWARD: Final = "0 -1 0"  # positive angle swings the limb's lower end to +x
_FLEX_BACKWARD: Final = "0 1 0"  # positive angle swings it to -x (knee flexion)
_LINK_MASS_KG: Final = 1.0  # kinematic bodies: masses only keep PyBullet's loader happy

# Walking cycle amplitudes, radians: a symmetric simplification of normal-gait sagittal
# kinematics (hip ~ +25/-15 deg, knee peak ~60 deg in swing, arm swing ~ +-20 deg).
HIP_SWING_RAD: Final = math.radians(22.0)
KNEE_STANCE_RAD: Final = math.radians(5.0)
KNEE_SWING_RAD: Final = math.radians(55.0)
SHOULDER_SWING_RAD: Final = math.radians(18.0)
ELBOW_MEAN_RAD: Final = math.radians(20.0)
ELBOW_SWING_RAD: Final = math.radians(10.0)


@dataclass(frozen=True)
class HumansConfig:
    """The ``humans`` config group (schema and defaults): every pedestrian's body and gait.

    Attributes:
        height_m: standing height of the articulated bodies, metres.
        body_radius_m: collision / personal radius, metres (ORCA's radius; also used by metrics).
        stride_length_m: distance walked in one full gait cycle (two steps), metres.
        standing_speed_mps: below this a pedestrian stands still (gait frozen, heading held), m/s.
    """

    height_m: float = 1.75
    body_radius_m: float = 0.2
    stride_length_m: float = 1.4
    standing_speed_mps: float = 0.1

    def __post_init__(self) -> None:
        for name in ("body_radius_m", "stride_length_m"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"humans.{name}", f"must be > 0, got {getattr(self, name)}")
        if not self.standing_speed_mps >= 0:
            raise ConfigError("humans.standing_speed_mps", f"must be >= 0, got {self.standing_speed_mps}")


@dataclass(frozen=True)
class HumanBody:
    """Dimensions of the generated body, derived from its height.

    Attributes:
        height_m: standing height (soles to crown), metres (``humans.height_m``).
    """

    height_m: float

    def __post_init__(self) -> None:
        if not (0.5 <= self.height_m <= 2.5):
            raise ConfigError("humans.height_m", f"must be in [0.5, 2.5] m, got {self.height_m}")

    @property
    def thigh_len_m(self) -> float:
        """Hip joint to knee joint, metres."""
        return (_HIP_Z - _KNEE_Z) * self.height_m

    @property
    def shin_len_m(self) -> float:
        """Knee joint to the ground (the shin box reaches the ground), metres."""
        return _KNEE_Z * self.height_m


def gait_phase_rad(distance_walked_m: float | np.ndarray, stride_length_m: float) -> float | np.ndarray:
    """Gait phase from the distance walked: one full cycle (two steps) per stride length.

    The phase only advances when the pedestrian moves, so a standing pedestrian stands still.

    Args:
        distance_walked_m: path length walked so far, metres (scalar or array).
        stride_length_m: distance covered by one full gait cycle, metres (> 0).

    Returns:
        Phase in [0, 2 pi), radians, same shape as ``distance_walked_m``.
    """
    if not stride_length_m > 0:
        raise ConfigError("humans.stride_length_m", f"must be > 0, got {stride_length_m}")
    return np.mod(TWO_PI * np.asarray(distance_walked_m, dtype=np.float64) / stride_length_m, TWO_PI)


def walking_joint_angles(phase_rad: float, amplitude: float) -> np.ndarray:
    """Joint angles of the walking cycle at a phase.

    The left leg leads at phase 0 (hip = HIP_SWING sin(phase)); the right leg is half a cycle
    behind; each arm swings with the opposite leg. The knee flexes while its leg swings forward.

    Args:
        phase_rad: gait phase, radians (see :func:`gait_phase_rad`).
        amplitude: 0 (standing: all angles 0) to 1 (normal walk); scales every angle.

    Returns:
        (8,) float64 radians in :data:`JOINT_NAMES` order.
    """
    legs: list[float] = []
    arms: list[float] = []
    for offset in (0.0, math.pi):  # left, right
        swing = math.sin(phase_rad + offset)
        forward = max(0.0, math.cos(phase_rad + offset))  # > 0 while the leg swings forward
        legs += [HIP_SWING_RAD * swing, KNEE_STANCE_RAD + KNEE_SWING_RAD * forward * forward]
        # Each arm swings against the leg on its side.
        arms += [-SHOULDER_SWING_RAD * swing, ELBOW_MEAN_RAD - ELBOW_SWING_RAD * swing]
    return np.array(legs + arms) * amplitude


def base_height_m(joint_angles_rad: np.ndarray, body: HumanBody) -> float:
    """Height to put the base frame at so the lowest shin corner just touches the ground.

    With the base on the ground the lowest point of a leg is at
    ``hip_z - thigh cos(hip) - shin cos(hip - knee) - section/2 |sin(hip - knee)|``; the base is
    moved by minus the lower of the two legs' values, so walking legs neither float nor sink.

    Args:
        joint_angles_rad: (8,) radians in :data:`JOINT_NAMES` order.
        body: the body's dimensions.

    Returns:
        Base z, metres: 0 when standing straight, usually slightly negative while walking.
    """
    thigh, shin = body.thigh_len_m, body.shin_len_m
    half_section = _SHIN_SECTION * body.height_m / 2.0
    hip_l, knee_l, hip_r, knee_r = (float(a) for a in joint_angles_rad[:4])
    lowest = math.inf
    for hip, shin_tilt in ((hip_l, hip_l - knee_l), (hip_r, hip_r - knee_r)):
        z = (
            thigh * (1.0 - math.cos(hip))
            + shin * (1.0 - math.cos(shin_tilt))
            - half_section * abs(math.sin(shin_tilt))
        )  # fmt: skip
        lowest = min(lowest, z)
    return -lowest


def human_urdf_text(body: HumanBody) -> str:
    """The URDF document of one pedestrian body (see module docstring for frames)."""
    h = body.height_m
    trunk = _box((0, 0, sum(_TRUNK_Z) / 2), (*_TRUNK_SIZE, _TRUNK_Z[1] - _TRUNK_Z[0]), h)
    head = _box((0, 0, sum(_HEAD_Z) / 2), (*_HEAD_SIZE, _HEAD_Z[1] - _HEAD_Z[0]), h)
    parts = [_link("base", trunk + head)]
    thigh, upper = _HIP_Z - _KNEE_Z, _UPPER_ARM_LEN
    for side, sign in (("l", 1.0), ("r", -1.0)):
        hip = (0.0, sign * _HIP_HALF_SPACING, _HIP_Z)
        shoulder = (0.0, sign * _SHOULDER_HALF_SPACING, _SHOULDER_Z)
        parts += _limb(f"hip_{side}", "base", f"thigh_{side}", hip, _FLEX_FORWARD, _THIGH_SECTION, thigh, h)
        parts += _limb(f"knee_{side}", f"thigh_{side}", f"shin_{side}", (0.0, 0.0, -thigh), _FLEX_BACKWARD,
                       _SHIN_SECTION, _KNEE_Z, h)  # fmt: skip
        parts += _limb(f"shoulder_{side}", "base", f"arm_{side}", shoulder, _FLEX_FORWARD,
                       _ARM_SECTION, upper, h)  # fmt: skip
        parts += _limb(f"elbow_{side}", f"arm_{side}", f"forearm_{side}", (0.0, 0.0, -upper), _FLEX_FORWARD,
                       _FOREARM_SECTION, _FOREARM_LEN, h)  # fmt: skip
    body_xml = "\n".join(parts)
    return f'<?xml version="1.0"?>\n<robot name="pedestrian_{h:.3f}m">\n{body_xml}\n</robot>\n'


def build_human_urdf(body: HumanBody, cache_root: Path | None = None) -> Path:
    """Write the body's URDF into the cache (once; the name is a hash of its content).

    The write is atomic (temporary file + rename), so concurrent workers never read a partial
    file.

    Args:
        body: the body's dimensions.
        cache_root: directory for the file; ``common.paths.cache_dir()`` when None.

    Returns:
        Path of ``human_<hash>.urdf``.
    """
    text = human_urdf_text(body)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    root = Path(cache_root) if cache_root is not None else cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    path = root / f"human_{digest}.urdf"
    if not path.is_file():
        fd, tmp = tempfile.mkstemp(dir=root, prefix=".human_", suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
        logger.debug("wrote %s", path)
    return path


def _limb(
    joint: str,
    parent: str,
    child: str,
    joint_xyz: tuple[float, float, float],
    axis: str,
    section: float,
    length: float,
    height_m: float,
) -> list[str]:
    """A child link holding one box that hangs ``length`` below its revolute joint.

    ``joint_xyz`` (in the parent's frame), ``section`` and ``length`` are fractions of height.
    """
    box = _box((0.0, 0.0, -length / 2), (section, section, length), height_m)
    return [
        _link(child, box),
        f'<joint name="{joint}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f"{_origin(joint_xyz, height_m)}<axis xyz=\"{axis}\"/>"
        '<limit lower="-3.1416" upper="3.1416" effort="100" velocity="10"/></joint>',
    ]


def _origin(xyz: tuple[float, float, float], height_m: float) -> str:
    x, y, z = (v * height_m for v in xyz)
    return f'<origin xyz="{x:.5f} {y:.5f} {z:.5f}"/>'


def _box(xyz: tuple[float, float, float], size: tuple[float, float, float], height_m: float) -> str:
    """A visual box and an identical collision box; position and size in fractions of height."""
    sx, sy, sz = (v * height_m for v in size)
    geometry = f'{_origin(xyz, height_m)}<geometry><box size="{sx:.5f} {sy:.5f} {sz:.5f}"/></geometry>'
    rgba = " ".join(f"{c:g}" for c in BODY_RGBA)
    material = f'<material name="body"><color rgba="{rgba}"/></material>'
    return f"<visual>{geometry}{material}</visual><collision>{geometry}</collision>"


def _link(name: str, boxes: str) -> str:
    inertia = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    return f'<link name="{name}"><inertial><mass value="{_LINK_MASS_KG}"/>{inertia}</inertial>{boxes}</link>'
