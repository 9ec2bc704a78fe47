"""``python -m train.depth_reliance <policy.pt> [--data-root DIR]``: does a trained policy use its depth view?

Imitation on smooth replays can predict the next velocity from the past positions alone (the inertia
shortcut of issue 13). This measures it on the checkpoint's fine-tuning validation windows (held out
of training, the windows behind the trainer's ``val`` numbers), computing the velocity loss ``Lv``
three ways with the same positions, goal and targets:

- ``as seen``: each window with its own depth history;
- ``views swapped``: each window's depth history replaced by that of the window at the same place
  of the batch half the validation set away (another pedestrian, or the same one much later);
- ``open view``: every frame ``p = 1`` (nothing within d_max);

and how far the predicted velocity moves when the views are swapped (mean ``|v_swapped - v|``, in
the run's velocity frame, m/s) against the mean predicted speed. ``Lv`` barely rising when every
window sees someone else's view says the velocity comes from the positions and the goal, not from
what the agent sees. A probe asks whether what it reads there is where people are: each window's
views get a person standing straight ahead that the walker approaches, 1 m away in the last frame and
:data:`PERSON_STEP_M` farther in each earlier one (:func:`with_person_approached`, drawn with the camera
of the run's fine-tuning data), and the mean change of the predicted velocity and of its speed is
reported; a walker that avoids what it sees must slow down or turn. It also counts the frame embedding's dead units: outputs of the frame encoder
(CNN + MLP, ``frame_mlp[-1]`` wide) that are never positive on any validation frame. Behind a ReLU
such a unit passes neither signal nor gradient; when all are dead the policy is blind. Full batches
only (the last partial one is left out and counted).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch
from omegaconf import OmegaConf

from common.errors import ConfigError, FactoryError, InputFileError
from common.paths import compose_config
from train.checkpoint import Checkpoint, read_checkpoint
from factory.dataset.manifest import manifest_location, read_manifest
from train.config import register_configs
from train.index import StageData
from train.data import WindowStream, make_loader, plan_epoch
from train.loop import LossParams, forward_with_loss
from train.model import DeepSocNav
from train.setup import index_run, loss_params, window_spec

Batch = dict[str, torch.Tensor]


@dataclass(frozen=True)
class Reliance:
    """Attributes:
    windows: validation windows measured (full batches); left_out: windows of the last partial batch.
    lv_as_seen, lv_views_swapped, lv_open_view: mean ``Lv`` per window, the run's units.
    velocity_change_mps: mean ``|v(views swapped) - v(as seen)|`` of the predictions.
    predicted_speed_mps: mean ``|v(as seen)|`` of the predictions (the scale of the change).
    dead_frame_units, frame_units: frame-embedding outputs never positive on the validation frames, of all.
    person_ahead_change_mps: mean ``|v(person ahead) - v(as seen)|``, the views :func:`with_person_approached`.
    person_ahead_speed_change_mps: mean ``|v(person ahead)| - |v(as seen)|`` (negative: it slows down).
    """

    windows: int
    left_out: int
    lv_as_seen: float
    lv_views_swapped: float
    lv_open_view: float
    velocity_change_mps: float
    predicted_speed_mps: float
    dead_frame_units: int
    frame_units: int
    person_ahead_change_mps: float
    person_ahead_speed_change_mps: float


PERSON_DISTANCE_M = 1.0  # the probe's person: this far straight ahead,
PERSON_HALF_WIDTH_M = 0.25  # this wide on each side of the optical axis,
PERSON_HEIGHT_M = 1.75  # from the ground to this height
PERSON_STEP_M = 0.13  # the probe walker's approach per frame: 1.3 m/s (BIWI's typical pace) at 10 Hz


def paint_person_ahead(frames: torch.Tensor, camera: dict, distance_m: float = PERSON_DISTANCE_M) -> torch.Tensor:
    """Frames with a flat upright person-sized box ``distance_m`` straight ahead, in front of what is there.

    Args:
        frames: (..., H, W) normalised depth ``p`` at the input resolution.
        camera: the factory's camera config (``hfov_deg``, ``eye_height_m``, ``max_range_m``), level.

    Returns:
        A new tensor: pixels whose ray meets the box (``|lateral| <= PERSON_HALF_WIDTH_M`` and height in
        ``[0, PERSON_HEIGHT_M]`` at ``distance_m``) take ``min(p, distance_m / max_range_m)``.
    """
    h, w = frames.shape[-2:]
    tan_h = math.tan(math.radians(float(camera["hfov_deg"])) / 2.0)
    tan_v = tan_h * h / w  # square pixels: vfov = 2 atan(tan(hfov / 2) H / W)
    lateral_m = ((torch.arange(w) + 0.5) / w * 2.0 - 1.0) * tan_h * distance_m
    height_m = float(camera["eye_height_m"]) + (1.0 - (torch.arange(h) + 0.5) / h * 2.0) * tan_v * distance_m
    mask = (height_m >= 0) & (height_m <= PERSON_HEIGHT_M)
    mask = mask[:, None] & (lateral_m.abs() <= PERSON_HALF_WIDTH_M)[None, :]
    p_box = distance_m / float(camera["max_range_m"])
    return torch.where(mask, frames.clamp(max=p_box), frames)


def with_person_approached(batch: Batch, camera: dict, distance_m: float = PERSON_DISTANCE_M,
                           step_m: float = PERSON_STEP_M) -> Batch:
    """``batch`` whose windows see a standing person straight ahead, drawn nearer each frame as the walker
    approaches it: step ``s`` of ``T`` at ``distance_m + (T - 1 - s) step_m`` (:func:`paint_person_ahead`).

    The frames are no longer shared between windows (window b's step s is frame ``b T + s``); each
    window's next frame (the depth head's target) is kept as it was.
    """
    b, t = batch["index"].shape
    own = batch["frames"][batch["index"]]  # (B, T, H, W)
    painted = torch.stack([paint_person_ahead(own[:, s], camera, distance_m + (t - 1 - s) * step_m)
                           for s in range(t)], dim=1)
    frames = torch.cat([painted.flatten(0, 1), batch["frames"][batch["next_index"]]])
    return {**batch, "frames": frames, "index": torch.arange(b * t).view(b, t), "next_index": b * t + torch.arange(b)}


def validation_batches(ckpt: Checkpoint, data_root: str | None) -> tuple[list[Batch], int, LossParams, dict]:
    """The checkpoint's fine-tuning validation windows as the trainer batches them (full batches),
    the windows of the partial batch left out, the run's loss settings, and the camera of its first
    fine-tuning dataset (its manifest's ``config.camera``).

    Raises:
        ConfigError: the run held no validation trajectories, or fewer windows than one batch.
    """
    register_configs()
    cfg = compose_config("train", [])  # today's schema and defaults under the run's config, so a run from
    OmegaConf.set_struct(cfg, False)   # before a setting existed reads as that setting's default
    cfg = OmegaConf.merge(cfg, ckpt.config)
    if data_root is not None:
        cfg.data.root = data_root
    cfg.data.workers = 0
    run = index_run(cfg)
    refs = run.stages["finetune"].val
    if not refs:
        raise ConfigError("data.val_fraction", "the checkpoint's fine-tuning stage held out no validation trajectories")
    spec = window_spec(cfg, run)
    plan = plan_epoch(refs, spec, epoch=0, seed=int(cfg.seed), stride=int(cfg.data.val_stride), shuffle=False,
                      world_size=1, workers=0, batch_size=int(cfg.data.batch_size), drop_last=False)
    stream = WindowStream(plan, 0, spec, ckpt.normaliser, 0, int(cfg.seed), 0, drop_last=False)
    batches = list(make_loader(stream, 0, False, int(cfg.data.prefetch_batches)))
    full = [b for b in batches if b["velocity"].shape[0] == plan.batch_size]
    if len(full) < 2:
        raise ConfigError("data.batch_size", f"{len(full)} full validation batch(es): need 2 to swap views between")
    left_out = sum(b["velocity"].shape[0] for b in batches) - plan.batch_size * len(full)
    # Lv without keyframe weights (loss.keyframe_mps), so checkpoints of every experiment compare
    return full, left_out, replace(loss_params(cfg, run), keyframe_mps=None), dataset_camera(run.stages["finetune"])


def dataset_camera(stage: StageData) -> dict:
    """The camera config (``hfov_deg``, ``eye_height_m``, ``max_range_m``) of a stage's first dataset.

    Raises:
        InputFileError: its manifest has no such ``config.camera`` entries.
    """
    location = stage.datasets[0].location
    camera = read_manifest(location).get("config", {}).get("camera", {})
    missing = [k for k in ("hfov_deg", "eye_height_m", "max_range_m") if k not in camera]
    if missing:
        raise InputFileError(manifest_location(location), f"config.camera has no {', '.join(missing)}")
    return dict(camera)


def _predict(model: DeepSocNav, batch: Batch, params: LossParams) -> tuple[float, torch.Tensor]:
    """(mean Lv over the batch, (B, 2) predicted velocities), on the CPU as the trainer computes them."""
    out, terms = forward_with_loss(model, batch, params, torch.device("cpu"), amp=False)
    return float(terms.velocity), out["velocity"]


def with_views_of(batch: Batch, other: Batch) -> Batch:
    """``batch`` with ``other``'s depth frames (window b sees other's window b); same size batches."""
    return {**batch, "frames": other["frames"], "index": other["index"], "next_index": other["next_index"]}


@torch.no_grad()
def depth_reliance(ckpt: Checkpoint, data_root: str | None = None) -> Reliance:
    """Measure :class:`Reliance` of ``ckpt`` on its validation windows (module docstring)."""
    batches, left_out, params, camera = validation_batches(ckpt, data_root)
    model = ckpt.build_model().eval()
    n = len(batches)
    seen = swapped = open_view = change = speed = person_change = person_speed = 0.0
    alive = torch.zeros(ckpt.model_spec.frame_mlp[-1], dtype=torch.bool)
    for j, batch in enumerate(batches):
        alive |= (model.frame_encoder(batch["frames"].unsqueeze(1)) > 0).any(dim=0)
        lv, v = _predict(model, batch, params)
        lv_swapped, v_swapped = _predict(model, with_views_of(batch, batches[(j + n // 2) % n]), params)
        lv_open, _ = _predict(model, {**batch, "frames": torch.ones_like(batch["frames"])}, params)
        seen, swapped, open_view = seen + lv, swapped + lv_swapped, open_view + lv_open
        change += float((v_swapped - v).norm(dim=1).mean())
        speed += float(v.norm(dim=1).mean())
        _, v_person = _predict(model, with_person_approached(batch, camera), params)
        person_change += float((v_person - v).norm(dim=1).mean())
        person_speed += float((v_person.norm(dim=1) - v.norm(dim=1)).mean())
    return Reliance(windows=n * batches[0]["velocity"].shape[0], left_out=left_out, lv_as_seen=seen / n,
                    lv_views_swapped=swapped / n, lv_open_view=open_view / n, velocity_change_mps=change / n,
                    predicted_speed_mps=speed / n, dead_frame_units=int((~alive).sum()), frame_units=len(alive),
                    person_ahead_change_mps=person_change / n, person_ahead_speed_change_mps=person_speed / n)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.depth_reliance", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="a trained checkpoint (<run>/checkpoints/policy.pt, or exported)")
    parser.add_argument("--data-root", help="where the run's datasets are now (default: the run's data.root)")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args(argv)
    try:
        result = depth_reliance(read_checkpoint(args.checkpoint), args.data_root)
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    r = result
    sys.stdout.write(
        f"{args.checkpoint}: {r.windows} validation windows ({r.left_out} of a partial batch left out)\n"
        f"  Lv as seen {r.lv_as_seen:.4f} | views swapped {r.lv_views_swapped:.4f} "
        f"(x{r.lv_views_swapped / r.lv_as_seen:.2f}) | open view {r.lv_open_view:.4f} "
        f"(x{r.lv_open_view / r.lv_as_seen:.2f})\n"
        f"  predictions move {r.velocity_change_mps:.3f} m/s when the views are swapped "
        f"(mean predicted speed {r.predicted_speed_mps:.3f} m/s)\n"
        f"  frame embedding: {r.dead_frame_units} of {r.frame_units} units never active\n"
        f"  a standing person approached to {PERSON_DISTANCE_M:g} m ahead moves the predictions {r.person_ahead_change_mps:.3f} m/s "
        f"(speed {r.person_ahead_speed_change_mps:+.3f} m/s)\n")
    if args.json:
        args.json.write_text(json.dumps({"checkpoint": str(args.checkpoint), **asdict(r)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
