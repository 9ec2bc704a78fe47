"""ETH BIWI Walking Pedestrians (Pellegrini et al., ICCV 2009): ``obsmat.txt`` reader.

``obsmat.txt`` has one row per observation, ``frame id x z y vx vz vy``, positions in world
metres and velocities in m/s (``z`` columns unused). Rows are annotated at 2.5 Hz, but the
frame numbers step by 6 in ``seq_eth`` and by 10 in ``seq_hotel``, so time comes from the
data itself: the frame step is the median difference of the sorted unique frame numbers,
``video_fps = step * source.annotation_hz`` (eth 15, hotel 25) unless ``source.video_fps``
is set, and ``t = frame / video_fps``. With this time base the file's velocity columns are
exactly the central differences of its positions (checked in the tests), which is how we
know the rate is right.

``groups.txt`` (``source.groups``, optional): one group per line, the ids walking together;
blank lines are ignored. Overlapping groups are merged (see
:func:`factory.sources.parsing.merge_groups`); a member's ``group_id`` is the smallest id of its group.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from common.errors import ConfigError, InputFileError
from factory.sources.parsing import Observations, assemble_tracks, integer_ids, read_lines, read_table, resolve_input
from factory.sources.registry import register_source
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)

OBSMAT_COLUMNS: Final = 8  # frame id x z y vx vz vy (BIWI ewap_dataset README)


@register_source("biwi_obsmat")
def read_biwi_obsmat(scene_cfg: SceneConfig, data_root: Path) -> TrackSet:
    """Read a BIWI scene (``scene.source.path`` = obsmat.txt, optional ``source.groups``)."""
    source = scene_cfg.source
    path = resolve_input(data_root, source.path, "scene.source.path")
    values, lines = read_table(path, OBSMAT_COLUMNS)
    video_fps = biwi_video_fps(path, values[:, 0], source.annotation_hz, source.video_fps)
    obs = Observations(
        ped_ids=integer_ids(path, values[:, 1], lines),
        times_s=values[:, 0] / video_fps,
        positions_m=values[:, [2, 4]],
        lines=lines,
        velocities_mps=values[:, [5, 7]],
    )
    groups = read_groups(resolve_input(data_root, source.groups, "scene.source.groups")) if source.groups else ()
    return assemble_tracks(path, obs, groups, frame_rate_hz=video_fps)


def biwi_video_fps(path: Path, frames: np.ndarray, annotation_hz: float, video_fps: float | None) -> float:
    """Rate of the frame numbers: ``source.video_fps`` if set, else frame step * annotation rate.

    Args:
        path: obsmat.txt (for messages).
        frames: (N,) frame numbers of all rows.
        annotation_hz: annotations per second (BIWI: 2.5).
        video_fps: explicit override, or ``None``.

    Raises:
        ConfigError: a non-positive rate in the config.
        InputFileError: the frame step cannot be derived (a single frame, or a zero step).
    """
    if video_fps is not None:
        if video_fps <= 0:
            raise ConfigError("scene.source.video_fps", f"must be > 0, got {video_fps}")
        return float(video_fps)
    if annotation_hz is None or annotation_hz <= 0:
        raise ConfigError("scene.source.annotation_hz", f"must be > 0, got {annotation_hz}")
    unique = np.unique(frames)
    if len(unique) < 2:
        raise InputFileError(path, "cannot derive the frame step from a single frame; set scene.source.video_fps")
    step = float(np.median(np.diff(unique)))
    fps = step * float(annotation_hz)
    log.debug("%s: frame step %g per annotation -> %g frames/s", path, step, fps)
    return fps


def read_groups(path: Path) -> list[list[int]]:
    """``groups.txt``: one line per group of integer ids; blank lines ignored.

    Raises:
        InputFileError: missing file, or a field that is not an integer (with its line).
    """
    groups: list[list[int]] = []
    for line_no, text in enumerate(read_lines(path), start=1):
        fields = text.split()
        if not fields:
            continue
        try:
            groups.append([int(field) for field in fields])
        except ValueError:
            raise InputFileError(path, f"group members must be integer ids, got {text.strip()!r}", line_no) from None
    return groups
