"""Tiny UCY scenes written by the tests: ``.vsp`` files (with or without an obstacle section), homographies
of either input convention, world-coordinate track files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from factory.config import SceneConfig, SourceConfig

IMAGE_SIZE = (720, 576)
# Image pixels -> metres, a camera looking straight down: x = 8 - 0.025 col, y = 5 + 0.02 row
# (the world turned by 180 degrees, like zara01's H.txt; Jacobian determinant -5e-4 < 0: unmirrored).
H_IMAGE = np.array([[-0.025, 0.0, 8.0], [0.0, 0.02, 5.0], [0.0, 0.0, 1.0]])


def centred_to_image(image_size: Sequence[float] = IMAGE_SIZE) -> np.ndarray:
    """(3, 3): ``[col, row, 1] = C @ [x, y, 1]`` for ``.vsp`` coordinates (centre origin, y up)."""
    width, height = image_size
    return np.array([[1.0, 0.0, width / 2], [0.0, -1.0, height / 2], [0.0, 0.0, 1.0]])


def centred_homography(h_image: np.ndarray, image_size: Sequence[float] = IMAGE_SIZE) -> np.ndarray:
    """The homography of the same camera written for ``.vsp`` coordinates (``homography_input: centred_y_up``)."""
    return h_image @ centred_to_image(image_size)


def vsp_text(splines: Sequence[Sequence[tuple[float, float, int]]],
             obstacles: Sequence[Sequence[tuple[float, float]]] | None = None) -> str:
    """A ``.vsp`` file: splines of ``(x, y, frame)`` control points, then an obstacle section if given."""
    lines = [f"{len(splines)} - the number of splines"]
    for points in splines:
        lines.append(f"{len(points)} - Num of control points")
        lines += [f"{x:.6f} {y:.6f} {frame} 90.000000 - (2D point, m_id)" for x, y, frame in points]
    if obstacles is not None:
        lines.append(f"{len(obstacles)} - the number of obstacles")
        for points in obstacles:
            lines.append(f"{len(points)} - Num of points")
            lines += [f"{x:.6f} {y:.6f} - (2D point)" for x, y in points]
    return "\n".join(lines) + "\n"


# Two walkers crossing the image: left to right along y = -100, and bottom to top along x = 50
# (vsp coordinates, 25 fps, 1 px per frame ~ 0.6 m/s).
WALKERS = [
    [(-300.0, -100.0, 0), (0.0, -100.0, 300), (300.0, -100.0, 600)],
    [(50.0, -250.0, 100), (50.0, 0.0, 350), (50.0, 250.0, 600)],
]


def write_ucy_scene(
    root: Path,
    splines: Sequence[Sequence[tuple[float, float, int]]] = WALKERS,
    obstacles: Sequence[Sequence[tuple[float, float]]] | None = None,
    homography: np.ndarray = H_IMAGE,
    homography_input: str = "image",
    **scene: object,
) -> DictConfig:
    """Write ``a.vsp`` and ``H.txt`` into ``root``; returns the scene config (over the real schema)."""
    (root / "a.vsp").write_text(vsp_text(splines, obstacles))
    np.savetxt(root / "H.txt", homography)
    source = SourceConfig(type="ucy_vsp", path="a.vsp", image_size_px=list(IMAGE_SIZE))
    cfg = OmegaConf.structured(SceneConfig(name="tiny_ucy", source=source, homography="H.txt",
                                           homography_input=homography_input))
    for key, value in scene.items():
        OmegaConf.update(cfg, key, value)
    return cfg


def write_world_tracks(path: Path, rows: Sequence[tuple[float, int, float, float]]) -> None:
    """A world-coordinate track file: ``frame id x y`` rows, tab-separated like the common collections."""
    path.write_text("".join(f"{frame:.1f}\t{ped:.1f}\t{x:.11g}\t{y:.11g}\n" for frame, ped, x, y in rows))
