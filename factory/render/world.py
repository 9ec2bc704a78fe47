"""One worker's PyBullet world: static map, ground, a pool of animated humans, depth views.

Build once, reset per step: the constructor opens a private DIRECT client (never share a
:class:`World` across processes), loads the map URDF(s), the ground and ``max_humans`` human
bodies (:class:`factory.render.human_pool.HumanPool`); :meth:`World.set_humans` then only records and
moves bodies, and :meth:`World.render_depth_m` renders a first-person planar-depth image.

Rendering cost (TinyRenderer, pybullet 3.2.7, measured) is ~28 ns per pixel of the requested
image (2.2-2.8 ms for 320x240 even when empty), plus ~50-100 us per shown body (on-screen or
not; ~3 us per hidden one), plus ~0.3 us per covered pixel (a ground plane filling the lower half
~10 ms, the Hotel map 7-13 ms). So, with the default :class:`RenderOptions`, TinyRenderer draws
humans only, and only where they can be:

* **Analytic ground**: the flat ground's depth is the closed form
  :meth:`CameraSpec.ground_depth_m`; the ground body stays loaded (for ray tests) with alpha 0.
* **Analytic static map**: every map link whose visuals are vertical prisms
  (:mod:`factory.render.static_prisms`: boxes, extruded meshes) is depth-rendered in numpy by
  :class:`factory.render.static_depth.StaticDepth` and hidden from TinyRenderer; other links stay
  rasterised (and then every view is rendered full-frame).
* **Culling**: humans that cannot appear in the view are hidden before each render.
* **Cropping**: only the pixel window the shown humans can cover is rasterised (an off-centre
  projection sampling the same rays, :meth:`CameraSpec.window_projection_matrix`), and nothing
  at all when no human is shown; the window is composited into the static image with ``min``.
* **Lazy posing**: bodies are moved only when a view shows them (:meth:`World.sync_bodies`
  before ray tests).

Bound of the difference to rendering everything (``RenderOptions.naive()`` with the same
ground), measured in tests/factory/render/test_static_depth.py, test_camera.py and test_world.py:
culling and lazy posing change nothing (bit-identical); the analytic map is within 0.07 mm of the
rasterised one (no pixel off by 1 cm in 450 real views); a cropped window's z-buffer differs by
<= 2 float32 ulp (< 0.2 mm at 7 m), and an occlusion-edge pixel may flip (~2e-5 of the pixels);
encoded in millimetres, <= 1e-4 of the pixels may differ by more than 1 mm. Against the
*rasterised* ground slab the analytic ground also reads the floor where the slab has ended (it
extends 10 m beyond the map bounds; at 7 m the camera sees 16.9 m sideways).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np

from common.errors import InputFileError
from common.quiet import quiet_fds
from factory.render.camera import CameraSpec, PixelWindow
from factory.render.human_pool import HIDDEN_RGBA, HumanPool, HumanPose
from factory.render.humans import HumanBody, HumansConfig, build_human_urdf
from factory.render.static_depth import Prism, StaticDepth
from factory.render.static_prisms import body_prisms

with quiet_fds(stdout=True, stderr=True):
    import pybullet as pb

logger = logging.getLogger(__name__)

__all__ = ["HumanPose", "RasterCall", "RenderOptions", "RenderStats", "World"]


@dataclass(frozen=True)
class RenderOptions:
    """How a :class:`World` renders (see the module docstring); the defaults are the fast path.

    Attributes:
        cull: hide humans that cannot be in view before each render.
        analytic_ground: closed-form ground depth instead of rasterising the ground body.
        analytic_static: numpy depth of the map's vertical prisms instead of rasterising them.
        crop: rasterise only the window the shown humans can cover (needs both analytic
            options; ignored otherwise, since then the map or ground must be rasterised).
        lazy_poses: move a body only when a view shows it.
    """

    cull: bool = True
    analytic_ground: bool = True
    analytic_static: bool = True
    crop: bool = True
    lazy_poses: bool = True

    @classmethod
    def naive(cls) -> RenderOptions:
        """Everything rasterised, every body shown and posed every step (the reference)."""
        return cls(cull=False, analytic_ground=False, analytic_static=False, crop=False, lazy_poses=False)


@dataclass(frozen=True)
class RasterCall:
    """One ``getCameraImage`` call as :meth:`World.prepare_view` sets it up.

    Attributes:
        window: the pixels rendered (the full image unless cropped).
        view_matrix, projection_matrix: column-major 16-tuples.
    """

    window: PixelWindow
    view_matrix: tuple[float, ...]
    projection_matrix: tuple[float, ...]


@dataclass
class RenderStats:
    """Cumulative counters of one World (seconds are CPU time of this process)."""

    views: int = 0  # depth images produced
    rasterised: int = 0  # getCameraImage calls
    raster_px: int = 0  # pixels requested from TinyRenderer
    pose_s: float = 0.0  # set_humans + showing/posing bodies before each render
    static_s: float = 0.0  # numpy depth of the map and ground
    raster_s: float = 0.0  # getCameraImage + z-buffer linearisation + composite


class World:
    """A private PyBullet client holding the scene and a reusable pool of human bodies.

    Args:
        camera: the first-person depth camera (the same for every viewer).
        humans_cfg: the bodies' settings (uses ``height_m``).
        map_urdfs: static scene URDFs, loaded once with a fixed base.
        max_humans: bodies loaded up front (the most pedestrians present at once).
        options: rendering shortcuts (all on by default; ``RenderOptions.naive()`` for none).
        ground_urdf: ground-plane URDF; loaded, and hidden from the camera when
            ``options.analytic_ground``.
        cache_root: where the human URDF is generated (``common.paths.cache_dir()`` if None).

    Raises:
        InputFileError: a URDF is missing or PyBullet cannot load it.
    """

    def __init__(
        self,
        camera: CameraSpec,
        humans_cfg: HumansConfig,
        map_urdfs: Sequence[Path] = (),
        max_humans: int = 0,
        options: RenderOptions = RenderOptions(),
        ground_urdf: Path | None = None,
        cache_root: Path | None = None,
    ) -> None:
        self.camera = camera
        self.options = options
        self.stats = RenderStats()
        self._projection = camera.projection_matrix()
        with quiet_fds(stdout=True, stderr=True):
            self._client: int | None = pb.connect(pb.DIRECT)
        try:
            prisms = self._load_static(map_urdfs, ground_urdf)
            self._static = StaticDepth(camera, prisms, ground=options.analytic_ground)
            body = HumanBody(height_m=float(humans_cfg.height_m))
            urdf = build_human_urdf(body, cache_root)
            self.humans = HumanPool(self._client, body, self._load_urdf, urdf, max_humans, options.lazy_poses)
        except BaseException:
            self.close()
            raise
        self._crop = options.crop and not self._raster_static

    # ----------------------------------------------------------------------------- loading

    def _load_urdf(self, path: Path, position_m: Sequence[float] = (0.0, 0.0, 0.0)) -> int:
        path = Path(path)
        if not path.is_file():
            raise InputFileError(path, "URDF not found")
        try:
            with quiet_fds(stdout=True, stderr=True):
                return pb.loadURDF(
                    str(path),
                    basePosition=position_m,
                    useFixedBase=True,
                    flags=pb.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
                    physicsClientId=self._client,
                )
        except pb.error as exc:
            raise InputFileError(path, f"PyBullet cannot load this URDF ({exc})") from None

    def _load_static(self, map_urdfs: Sequence[Path], ground_urdf: Path | None) -> list[Prism]:
        """Load the map and ground; hide what is drawn analytically; return the map's prisms."""
        self.map_body_ids = tuple(self._load_urdf(path) for path in map_urdfs)
        self._raster_static = False  # does TinyRenderer still draw any static link?
        prisms: list[Prism] = []
        for body in self.map_body_ids:
            if not self.options.analytic_static:
                self._raster_static = True
                continue
            found = body_prisms(body, self.client_id)
            prisms += found.prisms
            for link in found.analytic_links:
                pb.changeVisualShape(body, link, rgbaColor=HIDDEN_RGBA, physicsClientId=self._client)
            self._raster_static |= bool(found.raster_links)
        self.ground_body_id: int | None = None
        if ground_urdf is not None:
            self.ground_body_id = self._load_urdf(ground_urdf)
            if self.options.analytic_ground:
                for link in range(-1, pb.getNumJoints(self.ground_body_id, physicsClientId=self._client)):
                    pb.changeVisualShape(self.ground_body_id, link, rgbaColor=HIDDEN_RGBA, physicsClientId=self._client)
            else:
                self._raster_static = True
        logger.debug("loaded %d map URDF(s) (%d prisms), ground=%s", len(self.map_body_ids), len(prisms), ground_urdf)
        return prisms

    # ----------------------------------------------------------------------------- humans

    def set_humans(self, poses: Mapping[Hashable, HumanPose]) -> None:
        """Make the world's pedestrians exactly ``poses``: move, animate, add and remove bodies.

        Keys absent from ``poses`` leave the world (their body is hidden and parked, the slot
        returns to the pool); new keys take the lowest free slot, in iteration order. With
        lazy posing, bodies move when next rendered or read (:meth:`body_id`, :meth:`sync_bodies`).

        Args:
            poses: pedestrian key -> pose for this time step.
        """
        started = time.process_time()
        self.humans.set_poses(poses)
        self.stats.pose_s += time.process_time() - started

    def body_id(self, key: Hashable) -> int:
        """PyBullet body id of a pedestrian's body, at its current pose (for ray tests, debugging)."""
        return self.humans.body_id(key)

    def sync_bodies(self) -> None:
        """Move every body to its current pose (call before ray tests against the humans)."""
        self.humans.sync()

    @property
    def reach_m(self) -> float:
        """Largest horizontal distance of a human body from its base axis over a gait, metres."""
        return self.humans.reach_m

    @property
    def visibility_changes(self) -> int:
        """Human body show/hide toggles so far."""
        return self.humans.visibility_changes

    @property
    def client_id(self) -> int:
        """This world's PyBullet physicsClientId (pass it to every direct PyBullet call)."""
        if self._client is None:
            raise RuntimeError("World is closed")
        return self._client

    # ----------------------------------------------------------------------------- rendering

    def render_depth_m(self, key: Hashable) -> np.ndarray:
        """First-person depth from a pedestrian's eyes, its own body hidden.

        Args:
            key: a pedestrian currently in the world.

        Returns:
            (H, W) float32 planar depth, metres, ``max_range_m`` where nothing is in range.
        """
        pose = self.humans.pose(key)
        return self.render_depth_m_at(pose.x_m, pose.y_m, pose.heading_rad, hide_key=key)

    def render_depth_m_at(
        self, x_m: float, y_m: float, heading_rad: float, hide_key: Hashable | None = None
    ) -> np.ndarray:
        """Depth from a free camera at eye height above ``(x_m, y_m)``, looking along a heading.

        Args:
            x_m, y_m: camera ground position, world metres.
            heading_rad: viewing direction, counter-clockwise from world +x.
            hide_key: a pedestrian whose body is hidden for this view (e.g. the camera's owner).

        Returns:
            (H, W) float32 planar depth, metres, ``max_range_m`` where nothing is in range.
        """
        stats = self.stats
        started = time.process_time()
        depth = self._static.depth_m(x_m, y_m, heading_rad)
        stats.static_s += time.process_time() - started
        call = self.prepare_view(x_m, y_m, heading_rad, hide_key)
        if call is not None:
            started = time.process_time()
            rows, cols = call.window.slices
            window = depth[rows, cols]
            np.minimum(window, self.rasterise(call), out=window)
            stats.raster_s += time.process_time() - started
        stats.views += 1
        return depth

    def prepare_view(
        self, x_m: float, y_m: float, heading_rad: float, hide_key: Hashable | None = None
    ) -> RasterCall | None:
        """Show and pose exactly the bodies this view needs; the TinyRenderer call it then needs.

        Returns:
            The call, or None when TinyRenderer has nothing to draw (the view is then exactly
            the static depth).
        """
        started = time.process_time()
        pool = self.humans
        wanted = self._wanted_bodies(x_m, y_m, heading_rad, hide_key)
        pool.show_exactly(wanted)
        window: PixelWindow | None = self.camera.full_window
        if self._crop:
            window = pool.window(x_m, y_m, heading_rad, self.camera)
        elif not self._raster_static and not wanted.any():
            window = None
        self.stats.pose_s += time.process_time() - started
        if window is None:
            return None
        view = self.camera.view_matrix(x_m, y_m, heading_rad)
        full = window == self.camera.full_window
        projection = self._projection if full else self.camera.window_projection_matrix(window)
        return RasterCall(window, view, projection)

    def view_order(self, keys: Sequence[Hashable]) -> list[Hashable]:
        """One step's viewers in an order needing few body show/hide changes between their views.

        Greedy: from the bodies shown now, repeatedly take the viewer whose view needs the fewest
        changes (ties: the earlier key). The images do not depend on the order, only the time
        spent recolouring bodies does (each change is 10 ``changeVisualShape`` calls).

        Args:
            keys: pedestrians currently in the world.
        """
        if not self.options.cull or len(keys) < 2:
            return list(keys)
        started = time.process_time()
        wanted = []
        for key in keys:
            pose = self.humans.pose(key)
            wanted.append(self._wanted_bodies(pose.x_m, pose.y_m, pose.heading_rad, key))
        order, current, left = [], self.humans.shown, list(range(len(keys)))
        while left:
            best = min(left, key=lambda i: (int(np.count_nonzero(wanted[i] != current)), i))
            left.remove(best)
            order.append(keys[best])
            current = wanted[best]
        self.stats.pose_s += time.process_time() - started
        return order

    def _wanted_bodies(self, x_m: float, y_m: float, heading_rad: float, hide_key: Hashable | None) -> np.ndarray:
        """(N,) bool: the bodies a view shows (present, not hidden, in view if culling)."""
        pool = self.humans
        wanted = pool.active.copy()
        if hide_key is not None:
            wanted[pool.slot(hide_key)] = False
        if self.options.cull and wanted.any():
            wanted &= pool.in_view(x_m, y_m, heading_rad, self.camera)
        return wanted

    def rasterise(self, call: RasterCall) -> np.ndarray:
        """Run one TinyRenderer call; its window's planar depth, (h, w) float32 metres."""
        window = call.window
        _, _, _, zbuffer, _ = pb.getCameraImage(
            window.width_px,
            window.height_px,
            call.view_matrix,
            call.projection_matrix,
            shadow=0,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self._client,
        )
        self.stats.rasterised += 1
        self.stats.raster_px += window.area_px
        return self.camera.zbuffer_to_depth_m(zbuffer, window)

    # ----------------------------------------------------------------------------- lifetime

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client is not None:
            pb.disconnect(physicsClientId=self._client)
            self._client = None

    def __enter__(self) -> World:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
