"""``python -m factory.preview +scene=hotel out_dir=DIR`` (console script ``socnav-preview``): look at a scene
before rendering it.

Writes into ``out_dir``:
- ``<scene>_top.png``: the dataset's ``reference.png`` with the obstacle polygons, the authored
  geometry and every track drawn over it (world metres mapped back to pixels through the homography;
  scenes without a homography are drawn in metres on a blank canvas);
- ``<scene>_depth_strip.png``: depth frames from one pedestrian's eyes (``preview.ped_id``, default
  the pedestrian who walks farthest), every ``preview.every`` frames, near = dark.

The scene is built as a factory run builds it, with all its checks (``factory.scene.load``: the
handedness of the homography, implausible tracks, geometry on the walkways; each logged), so this
is also the quick way to check a new scene. Bad input is one line and exit 2, and ``out_dir`` is
created only once everything has been read and rendered.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from common.cli import hydra_app  # noqa: E402
from common.errors import ConfigError, FactoryError, InputFileError  # noqa: E402
from common.geometry import polyline_length_m  # noqa: E402
from common.paths import resolve_data_root  # noqa: E402
from factory.config import SceneConfig, register_configs, validate_camera  # noqa: E402
from factory.sources.parsing import scene_homography  # noqa: E402

if TYPE_CHECKING:
    from factory.scene.load import Scene

log = logging.getLogger("factory.preview")


def read_reference_image(scene_cfg: SceneConfig, data_root: Path) -> np.ndarray | None:
    """``scene.reference_image`` as (H, W, 3) uint8 RGB, or ``None`` when the scene has none (or no homography).

    Raises:
        InputFileError: the image is missing or unreadable.
    """
    if not (scene_cfg.reference_image and scene_cfg.homography):
        return None
    path = data_root / scene_cfg.reference_image
    if not path.is_file():
        raise InputFileError(path, "reference image not found (scene.reference_image)")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputFileError(path, "not a readable image (scene.reference_image)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def draw_top_view(cfg: DictConfig, scene: Scene, data_root: Path, reference: np.ndarray | None, path: Path) -> None:
    """Obstacles, authored boxes and tracks over the reference image (world metres without a homography)."""
    homography = scene_homography(cfg.scene, data_root) if cfg.scene.homography else None

    def to_pixels(xy: np.ndarray) -> np.ndarray:
        return xy if homography is None else homography.world_to_pixels(xy)

    fig, ax = plt.subplots(figsize=(10, 8), dpi=100)
    if reference is not None:
        ax.imshow(reference)
    for poly in scene.obstacles.polygons:
        px = to_pixels(np.vstack([poly, poly[:1]]))
        ax.plot(px[:, 0], px[:, 1], color="red", lw=1.5)
    for box in scene.boxes:
        px = to_pixels(np.vstack([box.corners_m(), box.corners_m()[:1]]))
        ax.plot(px[:, 0], px[:, 1], color="orange", lw=1.5)
    for track in scene.tracks.tracks:
        px = to_pixels(track.positions_m)
        ax.plot(px[:, 0], px[:, 1], lw=0.6, alpha=0.7)
    if homography is None:
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    ax.set_title(f"{cfg.scene.name}: obstacles (red), authored geometry (orange), {len(scene.tracks.tracks)} tracks")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def depth_strip(cfg: DictConfig, scene: Scene, ped_id: int | None, every: int, count: int) -> tuple[int, np.ndarray]:
    """Render ``count`` frames (every ``every``-th) of one pedestrian; returns (ped_id, (count, H, W) metres)."""
    from factory.run.pipeline import build_population
    from factory.run.render_unit import UnitRenderer, WorldSpec
    from factory.run.units import plan_units

    world, _, _ = build_population(cfg, scene)
    if not world:
        raise FactoryError(f"scene {scene.name} has no usable pedestrians")
    if ped_id is None:
        posed = max(world, key=lambda t: polyline_length_m(t.track.positions_m))  # the farthest walker
    else:
        matches = [t for t in world if t.track.ped_id == ped_id]
        if not matches:
            raise ConfigError("preview.ped_id", f"no pedestrian {ped_id} in scene {scene.name}")
        posed = matches[0]
    spec = WorldSpec.from_config(cfg, scene.name, scene.map_urdf, scene.ground_urdf, world)
    renderer = UnitRenderer(spec)
    try:
        frames_mm = renderer.render_frames(plan_units([posed], 1)[0])[posed.key]
    finally:
        renderer.close()
    picked = frames_mm[::every][:count].astype(np.float32) / 1000.0
    return int(posed.track.ped_id), picked


def save_strip(frames_m: np.ndarray, max_range_m: float, path: Path, title: str) -> None:
    """Frames side by side, grey scale (near = dark, d_max = white)."""
    fig, axes = plt.subplots(1, len(frames_m), figsize=(3.2 * len(frames_m), 2.8), dpi=100, squeeze=False)
    for ax, frame in zip(axes[0], frames_m):
        ax.imshow(frame, cmap="gray", vmin=0, vmax=max_range_m)
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run_preview(cfg: DictConfig) -> list[Path]:
    """Write the top view and the depth strip; returns their paths.

    Every input is read and the strip rendered before ``out_dir`` is created, so bad input leaves
    nothing behind.
    """
    from factory.scene.load import load_scene

    if cfg.scene is None:
        raise ConfigError("scene", "no scene selected: add +scene=NAME (e.g. +scene=hotel)")
    validate_camera(cfg.camera)
    data_root = resolve_data_root(cfg.data_root)
    scene = load_scene(cfg.scene, data_root)
    reference = read_reference_image(cfg.scene, data_root)
    opts = cfg.preview
    ped_id, frames = depth_strip(cfg, scene, opts.ped_id, opts.every, opts.count)
    out_dir = Path(cfg.out_dir or f"outputs/preview/{cfg.scene.name}").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    top = out_dir / f"{scene.name}_top.png"
    draw_top_view(cfg, scene, data_root, reference, top)
    strip = out_dir / f"{scene.name}_depth_strip.png"
    save_strip(frames, cfg.camera.max_range_m, strip, f"{scene.name}: pedestrian {ped_id}, every {opts.every} frames")
    return [top, strip]


@hydra_app("factory", register_configs, log, hint="interrupted")
def main(cfg: DictConfig) -> None:
    """Draw the scene's top view and depth strip into ``out_dir``."""
    for path in run_preview(cfg):
        log.info("wrote %s", path)


if __name__ == "__main__":
    main()
