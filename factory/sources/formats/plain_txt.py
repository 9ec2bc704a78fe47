"""Plain ``frame id x y`` text files (the trajectory-prediction benchmarks' ``.txt``).

One observation per line, whitespace-separated (tabs or spaces). ``frame`` counts frames at
``source.video_fps`` (required: the files do not say their rate), ``t = frame / video_fps``.
``x y`` are world metres, or image pixels when ``scene.homography`` is set (converted with it
and ``scene.pixel_order``). Velocities are finite differences of the positions.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Final

from common.errors import ConfigError
from factory.sources.parsing import (
    Observations,
    assemble_tracks,
    integer_ids,
    read_table,
    resolve_input,
    scene_homography,
)
from factory.sources.registry import register_source
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

PLAIN_COLUMNS: Final = 4  # frame id x y


@register_source("plain_txt")
def read_plain_txt(scene_cfg: SceneConfig, data_root: Path) -> TrackSet:
    """Read a ``frame id x y`` file (``scene.source.path``; ``scene.source.video_fps`` required)."""
    source = scene_cfg.source
    if source.video_fps is None or source.video_fps <= 0:
        raise ConfigError("scene.source.video_fps", f"plain_txt needs the frame rate (> 0), got {source.video_fps}")
    path = resolve_input(data_root, source.path, "scene.source.path")
    values, lines = read_table(path, PLAIN_COLUMNS)
    positions = values[:, 2:4]
    if scene_cfg.homography:
        positions = scene_homography(scene_cfg, data_root).pixels_to_world(positions)
    obs = Observations(
        ped_ids=integer_ids(path, values[:, 1], lines),
        times_s=values[:, 0] / float(source.video_fps),
        positions_m=positions,
        lines=lines,
    )
    return assemble_tracks(path, obs, frame_rate_hz=float(source.video_fps))
