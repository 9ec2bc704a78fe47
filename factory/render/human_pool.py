"""The reusable pool of animated pedestrian bodies in one PyBullet client.

Build once, reset per step: ``size`` bodies are loaded up front (parked below the ground,
alpha 0) and reused; pedestrians are identified by any hashable key, each owning one slot while
present. Slot assignment is deterministic: keys that left are released first, then new keys (in
the iteration order of the poses given to :meth:`HumanPool.set_poses`) take the lowest free slot.

Costs that shape this module (TinyRenderer, pybullet 3.2.7, measured): a shown body costs
~30-70 us per render wherever it is (its 120 triangles are transformed even off-screen), a
hidden (alpha 0) one ~3 us; recolouring a body is 10 ``changeVisualShape`` calls (~6 us each),
posing it ~5 us base + ~9 us joints. Hence:

* **Culling**: :meth:`in_view` tests each body's reach circle against the horizontal frustum;
  only bodies that may be in view are shown, and each slot's shown state is tracked, so only
  changes cost ``changeVisualShape`` calls.
* **Lazy posing** (``lazy_poses=True``): :meth:`set_poses` only records poses; a body is moved
  when it is next shown (or read through :meth:`body_id` / :meth:`sync`), so a pedestrian nobody
  looks at this step costs nothing in PyBullet.
"""

from __future__ import annotations

import heapq
import logging
import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from common.quiet import quiet_fds
from factory.render.camera import CameraSpec, PixelWindow
from factory.render.humans import BODY_RGBA, JOINT_NAMES, TWO_PI, HumanBody, base_height_m, walking_joint_angles

with quiet_fds(stdout=True, stderr=True):
    import pybullet as pb

logger = logging.getLogger(__name__)

PARK_POSITION_M: Final = (0.0, 0.0, -100.0)  # unused bodies wait far below the ground
NO_ROTATION: Final = (0.0, 0.0, 0.0, 1.0)  # identity quaternion (x, y, z, w)
HIDDEN_RGBA: Final = (*BODY_RGBA[:3], 0.0)  # alpha 0: TinyRenderer skips the shape
_REACH_SAMPLES: Final = 48  # gait phases sampled to measure a body's extent
_REACH_SLACK_M: Final = 0.02  # extra margin on top of the (already loose) link AABBs


@dataclass(frozen=True)
class HumanPose:
    """Where a pedestrian is and how far through its gait.

    Attributes:
        x_m, y_m: ground position, world metres.
        heading_rad: facing direction (the body's +x), counter-clockwise from world +x.
        gait_phase_rad: walking-cycle phase (see :func:`factory.render.humans.gait_phase_rad`).
        walking: False = standing still (legs and arms straight, gait ignored).
    """

    x_m: float
    y_m: float
    heading_rad: float
    gait_phase_rad: float = 0.0
    walking: bool = False


class HumanPool:
    """Bodies of one client, their slots, poses and visibility.

    Args:
        client: physicsClientId.
        body: the bodies' dimensions.
        load_urdf: ``(path, position_m) -> body id`` (the World's loader, which reports errors).
        urdf: the human URDF.
        size: bodies loaded up front (grows, with a warning, if more are ever needed).
        lazy_poses: move bodies only when shown or read (see module docstring).
    """

    def __init__(
        self,
        client: int,
        body: HumanBody,
        load_urdf: Callable[[Path, Sequence[float]], int],
        urdf: Path,
        size: int,
        lazy_poses: bool = True,
    ) -> None:
        self._client, self._dims, self._load, self._urdf = client, body, load_urdf, urdf
        self.lazy_poses = lazy_poses
        self.visibility_changes = 0  # body recolourings so far (for profiling and tests)
        self.placements = 0  # bodies moved so far
        self.bodies: list[int] = []
        self._free: list[int] = []  # min-heap of free slots
        self._slot_of: dict[Hashable, int] = {}
        self._pose: list[HumanPose | None] = []  # wanted pose per slot
        self._placed: list[HumanPose | None] = []  # pose the body is really in
        self._joints: list[tuple[float, ...] | None] = []
        self._xy_m = np.zeros((0, 2))
        self.active = np.zeros(0, dtype=bool)
        self.shown = np.zeros(0, dtype=bool)
        self.grow(max(1, size))
        names = [pb.getJointInfo(self.bodies[0], j, physicsClientId=client)[1].decode()
                 for j in range(pb.getNumJoints(self.bodies[0], physicsClientId=client))]  # fmt: skip
        self._joint_indices = [names.index(name) for name in JOINT_NAMES]
        self.reach_m, self.box_m = self._measure_extent(self.bodies[0])

    # ----------------------------------------------------------------------------- slots

    def grow(self, size: int) -> None:
        """Load bodies until the pool holds ``size`` (new bodies are parked and hidden)."""
        first = len(self.bodies)
        for slot in range(first, size):
            body = self._load(self._urdf, PARK_POSITION_M)
            self._set_rgba(body, HIDDEN_RGBA)
            self.bodies.append(body)
            self._pose.append(None)
            self._placed.append(None)
            self._joints.append(None)
            heapq.heappush(self._free, slot)
        grown = max(0, size - first)
        self._xy_m = np.vstack([self._xy_m, np.zeros((grown, 2))])
        self.active = np.concatenate([self.active, np.zeros(grown, dtype=bool)])
        self.shown = np.concatenate([self.shown, np.zeros(grown, dtype=bool)])

    def set_poses(self, poses: Mapping[Hashable, HumanPose]) -> None:
        """Make the present pedestrians exactly ``poses`` (absent keys leave, new keys join)."""
        for key in [k for k in self._slot_of if k not in poses]:
            self._release(key)
        for key, pose in poses.items():
            slot = self._slot_of.get(key)
            if slot is None:
                slot = self._acquire(key)
            self._pose[slot] = pose
            self._xy_m[slot, 0], self._xy_m[slot, 1] = pose.x_m, pose.y_m
            if not self.lazy_poses:
                self._place(slot)

    def slot(self, key: Hashable) -> int:
        """The slot of a present pedestrian (KeyError if absent)."""
        return self._slot_of[key]

    def body_id(self, key: Hashable) -> int:
        """PyBullet body id of a present pedestrian, moved to its current pose first."""
        slot = self._slot_of[key]
        self._place(slot)
        return self.bodies[slot]

    def pose(self, key: Hashable) -> HumanPose:
        pose = self._pose[self._slot_of[key]]
        assert pose is not None
        return pose

    def sync(self) -> None:
        """Move every present body to its pose (before ray tests or reading body state)."""
        for slot in self._slot_of.values():
            self._place(slot)

    def _acquire(self, key: Hashable) -> int:
        if not self._free:
            size = len(self.bodies) + 1
            logger.warning("human pool grown to %d bodies; pass max_humans >= %d", size, size)
            self.grow(size)
        slot = heapq.heappop(self._free)
        self._slot_of[key] = slot
        self.active[slot] = True
        return slot

    def _release(self, key: Hashable) -> None:
        slot = self._slot_of.pop(key)
        self._show(slot, False)
        pb.resetBasePositionAndOrientation(self.bodies[slot], PARK_POSITION_M, NO_ROTATION, physicsClientId=self._client)
        self._pose[slot] = self._placed[slot] = None  # parked: out of the way of ray tests too
        self.active[slot] = False
        heapq.heappush(self._free, slot)

    def _place(self, slot: int) -> None:
        """Move a body to its wanted pose (base, and joints only if they changed)."""
        pose = self._pose[slot]
        if pose is None or pose == self._placed[slot]:
            return
        body, cid = self.bodies[slot], self._client
        angles = walking_joint_angles(pose.gait_phase_rad, 1.0 if pose.walking else 0.0)
        z_m = base_height_m(angles, self._dims) if pose.walking else 0.0
        half = 0.5 * pose.heading_rad
        quat = (0.0, 0.0, math.sin(half), math.cos(half))
        pb.resetBasePositionAndOrientation(body, (pose.x_m, pose.y_m, z_m), quat, physicsClientId=cid)
        values = tuple(angles.tolist())
        if values != self._joints[slot]:
            pb.resetJointStatesMultiDof(body, self._joint_indices, [[a] for a in values], physicsClientId=cid)
            self._joints[slot] = values
        self._placed[slot] = pose
        self.placements += 1

    # ----------------------------------------------------------------------------- visibility

    def show_exactly(self, wanted: np.ndarray) -> None:
        """Show the slots in ``wanted`` ((N,) bool) and hide the rest; shown bodies are posed."""
        for slot in np.flatnonzero(wanted != self.shown):
            self._show(int(slot), bool(wanted[slot]))
        if self.lazy_poses:
            for slot in np.flatnonzero(wanted):
                self._place(int(slot))

    def in_view(self, x_m: float, y_m: float, heading_rad: float, camera: CameraSpec) -> np.ndarray:
        """(N,) bool: the slot's reach circle meets the horizontal view frustum (:meth:`CameraSpec.in_view`)."""
        forward, left = self._camera_coords(x_m, y_m, heading_rad)
        return camera.in_view(forward, left, self.reach_m)

    def window(self, x_m: float, y_m: float, heading_rad: float, camera: CameraSpec) -> PixelWindow | None:
        """Pixel window holding every pixel the shown bodies can cover (None if none can).

        Each shown body is bounded by its body-frame box over the whole gait
        (:attr:`box_m`), turned to its heading; the window covers those boxes' projections.
        """
        if not self.shown.any():
            return None
        slots = np.flatnonzero(self.shown)
        headings = np.array([self._pose[s].heading_rad for s in slots])  # type: ignore[union-attr]
        (x_lo, x_hi), (y_lo, y_hi) = self.box_m[0], self.box_m[1]
        local = np.array([[x_lo, y_lo], [x_hi, y_lo], [x_hi, y_hi], [x_lo, y_hi]])  # (4, 2)
        cos_b, sin_b = np.cos(headings)[:, None], np.sin(headings)[:, None]
        xs = self._xy_m[slots, 0:1] + local[None, :, 0] * cos_b - local[None, :, 1] * sin_b  # (N, 4)
        ys = self._xy_m[slots, 1:2] + local[None, :, 0] * sin_b + local[None, :, 1] * cos_b
        cos_h, sin_h = math.cos(heading_rad), math.sin(heading_rad)
        forward = (xs - x_m) * cos_h + (ys - y_m) * sin_h
        left = (ys - y_m) * cos_h - (xs - x_m) * sin_h
        return camera.window_of_boxes(
            (forward.min(axis=1), forward.max(axis=1)), (left.min(axis=1), left.max(axis=1)), self.box_m[2]
        )

    def _camera_coords(self, x_m: float, y_m: float, heading_rad: float) -> tuple[np.ndarray, np.ndarray]:
        cos_h, sin_h = math.cos(heading_rad), math.sin(heading_rad)
        dx = self._xy_m[:, 0] - x_m
        dy = self._xy_m[:, 1] - y_m
        return dx * cos_h + dy * sin_h, dy * cos_h - dx * sin_h

    def _show(self, slot: int, shown: bool) -> None:
        if self.shown[slot] == shown:
            return
        self._set_rgba(self.bodies[slot], BODY_RGBA if shown else HIDDEN_RGBA)
        self.shown[slot] = shown
        self.visibility_changes += 1

    def _set_rgba(self, body: int, rgba: tuple[float, float, float, float]) -> None:
        for link in range(-1, len(JOINT_NAMES)):
            pb.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=self._client)

    # ----------------------------------------------------------------------------- extent

    def _measure_extent(self, body: int) -> tuple[float, tuple[tuple[float, float], ...]]:
        """A body's extent over a whole gait, from its link AABBs (base at the origin, heading 0).

        Returns:
            (reach_m: largest horizontal distance from the base axis, metres;
            ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)): body-frame bounding box, metres),
            both with ``_REACH_SLACK_M`` added.
        """
        cid, slack = self._client, _REACH_SLACK_M
        lo_all, hi_all = np.full(3, np.inf), np.full(3, -np.inf)
        poses = [(walking_joint_angles(float(p), 1.0), True) for p in np.linspace(0.0, TWO_PI, _REACH_SAMPLES, endpoint=False)]
        poses.append((walking_joint_angles(0.0, 0.0), False))  # standing straight is the tallest
        for angles, walking in poses:
            base_z = base_height_m(angles, self._dims) if walking else 0.0
            pb.resetBasePositionAndOrientation(body, (0.0, 0.0, base_z), NO_ROTATION, physicsClientId=cid)
            pb.resetJointStatesMultiDof(body, self._joint_indices, [[a] for a in angles], physicsClientId=cid)
            for link in range(-1, len(JOINT_NAMES)):
                lo, hi = pb.getAABB(body, link, physicsClientId=cid)
                lo_all, hi_all = np.minimum(lo_all, lo), np.maximum(hi_all, hi)
        pb.resetBasePositionAndOrientation(body, PARK_POSITION_M, NO_ROTATION, physicsClientId=cid)
        corners = np.array([[x, y] for x in (lo_all[0], hi_all[0]) for y in (lo_all[1], hi_all[1])])
        reach = float(np.hypot(corners[:, 0], corners[:, 1]).max()) + slack
        box = tuple((float(lo_all[k]) - slack, float(hi_all[k]) + slack) for k in range(3))
        return reach, box
