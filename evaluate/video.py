"""Short GIFs of recorded episodes: the top view (left) beside the agent's depth view (right).

Top view: the scene's reference image (or a blank metre canvas), the goal circle, the ground-truth
path (grey), the agent's path so far, the replayed pedestrians (white discs of body radius; group
mates cyan), the agent (orange, with its heading and the camera's field of view edges). Depth view:
the frames recorded in the worker (near = dark, ``max_range_m`` = white). Written with Pillow.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Final

import numpy as np
from PIL import Image, ImageDraw

from evaluate.plots import SceneView
from evaluate.replay import CrowdReplay
from evaluate.types import EpisodeRecord, EpisodeSpec

_CANVAS_PX_PER_M: Final = 20.0  # scale of the blank canvas of scenes drawn in metres
_AGENT: Final = (255, 140, 0)
_GT: Final = (160, 160, 160)
_PATH: Final = (255, 200, 0)
_PED: Final = (255, 255, 255)
_MATE: Final = (0, 220, 255)
_GOAL: Final = (0, 255, 0)


class _Mapper:
    """World metres -> top-view pixels of the output frame."""

    def __init__(self, view: SceneView, width_px: int) -> None:
        self.view = view
        if view.on_image:
            h, w = view.image.shape[:2]
            self.scale = width_px / w
            image = (np.clip(view.image[..., :3], 0, 1) * 255).astype(np.uint8) if view.image.dtype != np.uint8 \
                else view.image[..., :3]
            self.background = Image.fromarray(image).resize((width_px, max(1, round(h * self.scale))))
        else:
            xmin, xmax, ymin, ymax = view.bounds_m
            self.scale = width_px / ((xmax - xmin) * _CANVAS_PX_PER_M)
            size = (width_px, max(1, round((ymax - ymin) * _CANVAS_PX_PER_M * self.scale)))
            self.background = Image.new("RGB", size, (40, 40, 40))
            draw = ImageDraw.Draw(self.background)
            for poly in view.obstacles:
                draw.polygon([tuple(p) for p in self(poly)], fill=(110, 110, 110))

    def __call__(self, xy_m: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy_m, float).reshape(-1, 2)
        if self.view.on_image:
            return self.view.homography.world_to_pixels(xy) * self.scale
        xmin, _, _, ymax = self.view.bounds_m
        px = np.column_stack([xy[:, 0] - xmin, ymax - xy[:, 1]]) * _CANVAS_PX_PER_M
        return px * self.scale

    def radius_px(self, at_m: np.ndarray, radius_m: float) -> float:
        centre = self(at_m)[0]
        ring = self(np.asarray(at_m, float).reshape(1, 2) + radius_m * np.array([[1, 0], [0, 1], [-1, 0], [0, -1]]))
        return max(1.0, float(np.mean(np.hypot(*(ring - centre).T))))


def _circle(draw: ImageDraw.ImageDraw, mapper: _Mapper, centre_m: np.ndarray, radius_m: float, **style) -> None:
    angles = np.linspace(0.0, 2 * math.pi, 33)
    ring = np.asarray(centre_m, float) + radius_m * np.column_stack([np.cos(angles), np.sin(angles)])
    draw.line([tuple(p) for p in mapper(ring)], **style)


def _top_view(
    mapper: _Mapper, spec: EpisodeSpec, record: EpisodeRecord, step: int, replay: CrowdReplay,
    success_radius_m: float, body_radius_m: float, hfov_deg: float,
) -> Image.Image:
    frame = mapper.background.copy()
    draw = ImageDraw.Draw(frame)
    _circle(draw, mapper, spec.goal_m, success_radius_m, fill=_GOAL, width=2)
    draw.line([tuple(p) for p in mapper(spec.gt_positions_m)], fill=_GT, width=1)
    draw.line([tuple(p) for p in mapper(record.positions_m[: step + 1])], fill=_PATH, width=2)
    crowd = replay.at(spec.first_frame + step, exclude=spec.key)
    for xy, group in zip(crowd.positions_m, crowd.group_ids):
        (cx, cy), r = mapper(xy)[0], mapper.radius_px(xy, body_radius_m)
        mate = spec.group_id >= 0 and group == spec.group_id
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], outline=_MATE if mate else _PED, width=2)
    here, heading = record.positions_m[step], float(record.headings_rad[step])
    (cx, cy), r = mapper(here)[0], mapper.radius_px(here, body_radius_m)
    draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=_AGENT)
    half = math.radians(hfov_deg) / 2.0
    for offset, length in ((0.0, 1.0), (half, 2.0), (-half, 2.0)):
        tip = here + length * np.array([math.cos(heading + offset), math.sin(heading + offset)])
        draw.line([tuple(mapper(here)[0]), tuple(mapper(tip)[0])], fill=_AGENT, width=1)
    return frame


def _palette(background: Image.Image) -> Image.Image:
    """A fixed GIF palette: the background's 180 main colours, 64 greys (depth), the overlay colours.

    Quantising every frame to one fixed palette (no dithering) is ~100x faster than an adaptive
    palette per frame and lets the GIF store only what changes.
    """
    base = background.quantize(colors=180, method=Image.Quantize.MEDIANCUT).getpalette()[: 180 * 3]
    greys = [v for level in np.linspace(0, 255, 64).round().astype(int) for v in (level, level, level)]
    overlay = [v for colour in (_AGENT, _GT, _PATH, _PED, _MATE, _GOAL) for v in colour]
    palette = Image.new("P", (1, 1))
    palette.putpalette(base + greys + overlay + [0] * (768 - len(base) - len(greys) - len(overlay)))
    return palette


def write_episode_gif(
    path: Path, view: SceneView, spec: EpisodeSpec, record: EpisodeRecord, replay: CrowdReplay,
    success_radius_m: float, body_radius_m: float, hfov_deg: float, width_px: int,
) -> None:
    """Write one episode's GIF (one frame per recorded depth frame, at the recording rate).

    Args:
        success_radius_m: the goal circle drawn; body_radius_m: the bodies' discs, metres.
        hfov_deg: the camera's field of view (its edges drawn from the agent).
        width_px: width of the top view.

    Raises:
        ValueError: the record holds no video frames.
    """
    if len(record.video_steps) == 0:
        raise ValueError(f"{record.policy} episode {record.episode}: no video frames recorded")
    mapper = _Mapper(view, width_px)
    palette = _palette(mapper.background)
    frames = []
    for step, depth in zip(record.video_steps, record.video_depth):
        top = _top_view(mapper, spec, record, int(step), replay, success_radius_m, body_radius_m, hfov_deg)
        h = top.height
        depth_img = Image.fromarray(depth).convert("RGB")
        depth_img = depth_img.resize((max(1, round(depth.shape[1] * h / depth.shape[0])), h), Image.NEAREST)
        canvas = Image.new("RGB", (top.width + depth_img.width, h))
        canvas.paste(top, (0, 0))
        canvas.paste(depth_img, (top.width, 0))
        ImageDraw.Draw(canvas).text((4, 4), f"{record.policy}  {view.name} #{spec.ped_id}  t={step * spec.dt_s:.1f} s",
                                    fill=(255, 255, 255))
        frames.append(canvas.quantize(palette=palette, dither=Image.Dither.NONE))
    step_ms = int(round(1000 * spec.dt_s * max(1, int(record.video_steps[1] - record.video_steps[0])
                                                if len(record.video_steps) > 1 else 1)))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=step_ms, loop=0)
