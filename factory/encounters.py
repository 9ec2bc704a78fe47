"""``python -m factory.encounters <dataset dir> [...] [--json PATH]``: how the recorded walkers respond to the
nearest person in their camera's view.

For every frame of every recorded trajectory of one split (``--split``, default ``train``, what training
sees) that has a frame one second later, the nearest *other* person in the camera's view is found among
everyone in that scene's world at that frame (real pedestrians, and with ``agents=synthetic | mixed`` the
synthetic walkers, rebuilt from the dataset's manifest exactly as the factory built them): present, centre
nearer than the camera's range, within half its horizontal field of view of the walker's body heading. The
frames are grouped by that distance (:data:`BANDS_M`, and "none in view"), and each group gives what the walker
did next: its speed change over the next step (``|v_{t+1}| - |v_t|``, the change a policy's target holds at
10 Hz), over the next second, and how far its direction of motion turned in that second. Each band is also
given for the frames where that person is *closing* (the distance shrinking at least :data:`CLOSING_MPS`, from
both velocities): people walking beside the walker, such as its group mates, are not. Only the tracks'
positions and velocities are read (no depth), so a dataset's groups cost seconds.

The question it answers: what reaction to a person close ahead does imitation of these walkers teach? With
``agents=mixed`` the closing frames are also split by who the nearest person is (``real``: a replayed
pedestrian, who does not react; ``synthetic``: a walker who avoids back).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Final

import numpy as np

from common.errors import FactoryError
from common.geometry import in_view
from common.paths import resolve_data_root
from factory.dataset.manifest import manifest_location, read_manifest, recorded_config
from factory.dataset.reader import dataset_dir
from factory.run.pipeline import build_population
from factory.scene.load import load_scene
from factory.sources.population import PosedTrack

log = logging.getLogger(__name__)

BANDS_M: Final = (0.0, 1.0, 2.0, 4.0)  # nearest-in-view distance groups [0, 1), [1, 2), [2, 4), [4, range)
CLOSING_MPS: Final = 0.5  # "closing": the distance to that person shrinking at least this fast
HORIZON_S: Final = 1.0  # "over the next second"


@dataclass(frozen=True)
class EncounterGroup:
    """The frames whose nearest person in view is in one distance band (or none is in view).

    Attributes:
        band: ``"0-1 m"``, ..., ``"4-7 m"`` or ``"none in view"``; ``nearest``: ``any``, ``closing`` (that person
            approaching, module docstring), or ``closing real`` / ``closing synthetic`` (with both sources).
        frames: how many; share: of all the frames counted.
        speed_change_step_mps: mean ``|v_{t+1}| - |v_t|``; speed_change_1s_mps: mean ``|v_{t+1s}| - |v_t|``.
        turn_1s_deg: mean absolute change of the direction of motion over the next second (frames where the
            walker moves at least 0.2 m/s at both ends).
    """

    band: str
    nearest: str
    frames: int
    share: float
    speed_change_step_mps: float
    speed_change_1s_mps: float
    turn_1s_deg: float


@dataclass(frozen=True)
class DatasetEncounters:
    """One dataset's groups. ``skipped_frames``: frames without a frame one second later (each trajectory's
    last second), not counted."""

    dataset: str
    split: str
    trajectories: int
    frames: int
    skipped_frames: int
    groups: list[EncounterGroup]


def nearest_in_view(
    xy_m: np.ndarray, heading_rad: float, others_xy_m: np.ndarray, half_fov_rad: float, range_m: float
) -> int:
    """Index of the nearest of ``others_xy_m`` (K, 2) in view of an agent at ``xy_m`` facing ``heading_rad``,
    or -1 if none is (centre distance below ``range_m``, bearing at most ``half_fov_rad``)."""
    seen = in_view(xy_m, heading_rad, others_xy_m, half_fov_rad, range_m)
    if not seen.any():
        return -1
    dist = np.hypot(*(others_xy_m[seen] - xy_m).T)
    return int(np.flatnonzero(seen)[np.argmin(dist)])


def _band(distance_m: float, range_m: float) -> str:
    if distance_m < 0:
        return "none in view"
    edges = [*BANDS_M, range_m]
    for low, high in zip(edges[:-1], edges[1:]):
        if distance_m < high:
            return f"{low:g}-{high:g} m"
    return "none in view"


def encounter_groups(
    world: Sequence[PosedTrack], recorded: Sequence[PosedTrack], rate_hz: float, hfov_deg: float, range_m: float,
    split: str = "train",
) -> DatasetEncounters:
    """The groups of one world (module docstring) for the ``recorded`` tracks of ``split``."""
    horizon = int(round(HORIZON_S * rate_hz))
    by_frame: dict[int, list[tuple[int, np.ndarray, np.ndarray, str]]] = {}
    for index, posed in enumerate(world):
        track = posed.track
        for frame, xy, vel in zip(track.frames, track.positions_m, track.velocities_mps):
            by_frame.setdefault(int(frame), []).append((index, xy, vel, track.source))
    index_of = {p.key: i for i, p in enumerate(world)}
    half_fov = math.radians(hfov_deg) / 2.0
    rows: list[tuple[float, str, float, float, float]] = []  # distance, who, dv step, dv 1 s, turn
    chosen = [p for p in recorded if p.split == split]
    skipped = 0
    for posed in chosen:
        me, track = index_of[posed.key], posed.track
        speed = np.hypot(*track.velocities_mps.T)
        skipped += min(horizon, len(track.frames))
        for t in range(len(track.frames) - horizon):
            present = [entry for entry in by_frame[int(track.frames[t])] if entry[0] != me]
            others = np.array([entry[1] for entry in present]).reshape(-1, 2)
            xy, v0, v1 = track.positions_m[t], track.velocities_mps[t], track.velocities_mps[t + horizon]
            k = nearest_in_view(xy, float(posed.headings_rad[t]), others, half_fov, range_m)
            who, distance = "", -1.0
            if k >= 0:
                offset = others[k] - xy
                distance = float(np.hypot(*offset))
                closing = -float(offset @ (present[k][2] - v0)) / max(distance, 1e-9) >= CLOSING_MPS
                who = f"closing {present[k][3]}" if closing else "beside"

            moving = speed[t] >= 0.2 and speed[t + horizon] >= 0.2
            turn = abs(math.remainder(math.atan2(v1[1], v1[0]) - math.atan2(v0[1], v0[0]), 2 * math.pi))
            rows.append((distance, who, speed[t + 1] - speed[t],
                         speed[t + horizon] - speed[t], math.degrees(turn) if moving else math.nan))
    return DatasetEncounters(dataset="", split=split, trajectories=len(chosen), frames=len(rows),
                             skipped_frames=skipped, groups=_groups(rows, range_m))


def _groups(rows: list[tuple[float, str, float, float, float]], range_m: float) -> list[EncounterGroup]:
    bands = [_band(r[0], range_m) for r in rows]
    names = [_band(low, range_m) for low in BANDS_M] + ["none in view"]
    closing = sorted({r[1] for r in rows if r[1].startswith("closing ")})
    groups = []
    for name in names:
        kinds = [] if name == "none in view" else ["closing", *(closing if len(closing) > 1 else [])]
        for nearest in ["any", *kinds]:
            picked = [r for r, b in zip(rows, bands)
                      if b == name and (nearest == "any" or r[1] == nearest or (nearest == "closing" and r[1] in closing))]
            values = np.array([r[2:] for r in picked], dtype=np.float64).reshape(-1, 3)
            turns = values[:, 2][~np.isnan(values[:, 2])]
            groups.append(EncounterGroup(
                band=name, nearest=nearest, frames=len(picked), share=len(picked) / max(len(rows), 1),
                speed_change_step_mps=float(values[:, 0].mean()) if len(picked) else math.nan,
                speed_change_1s_mps=float(values[:, 1].mean()) if len(picked) else math.nan,
                turn_1s_deg=float(turns.mean()) if len(turns) else math.nan,
            ))
    return groups


def dataset_encounters(path: str | Path, split: str = "train", data_root: str | None = None) -> DatasetEncounters:
    """:func:`encounter_groups` of a factory dataset, its world rebuilt from its manifest's config.

    Raises:
        FactoryError: not a finished dataset, or its scene's raw inputs are missing or malformed.
    """
    root = dataset_dir(path)
    recorded_cfg = recorded_config(read_manifest(root), manifest_location(root))
    scene = load_scene(recorded_cfg.scene, resolve_data_root(data_root))
    world, recorded, _ = build_population(recorded_cfg, scene)
    result = encounter_groups(world, recorded, float(recorded_cfg.rate_hz), float(recorded_cfg.camera.hfov_deg),
                              float(recorded_cfg.camera.max_range_m), split)
    return DatasetEncounters(**{**asdict(result), "dataset": Path(str(root)).name, "groups": result.groups})


def format_table(results: Sequence[DatasetEncounters]) -> str:
    """A plain-text table: one line per (dataset, band, nearest)."""
    head = f"{'dataset':<30} {'nearest in view':<15} {'who':<17} {'frames':>8} {'share':>6} " \
           f"{'dv next step':>13} {'dv next 1 s':>12} {'turn 1 s':>9}"
    lines = [head, "-" * len(head)]
    for res in results:
        for g in res.groups:
            lines.append(f"{res.dataset:<30} {g.band:<15} {g.nearest:<17} {g.frames:>8} {g.share:>6.1%} "
                         f"{g.speed_change_step_mps:>+9.4f} m/s {g.speed_change_1s_mps:>+8.3f} m/s "
                         f"{g.turn_1s_deg:>6.1f} deg")
        lines.append(f"{res.dataset}: {res.trajectories} {res.split}-split trajectories, {res.frames} frames counted, "
                     f"{res.skipped_frames} skipped (each trajectory's last {HORIZON_S:g} s)")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status (0 ok, 2 usage or input error)."""
    parser = argparse.ArgumentParser(prog="python -m factory.encounters", description=__doc__.split("\n\n")[0])
    parser.add_argument("datasets", nargs="+", help="factory dataset directories (or manifest.json)")
    parser.add_argument("--split", choices=("train", "test"), default="train", help="recorded trajectories of this split")
    parser.add_argument("--data-root", help="raw datasets root, if not the default (common.paths)")
    parser.add_argument("--json", type=Path, help="also write the groups here")
    args = parser.parse_args(argv)
    try:
        results = [dataset_encounters(path, args.split, args.data_root) for path in args.datasets]
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    sys.stdout.write(format_table(results))
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    from common.cli import interruptible

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    sys.exit(interruptible(main, hint="interrupted"))
