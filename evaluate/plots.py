"""Report figures: each policy's trajectories over the scene's ``reference.png``, metric bar charts.

World metres go to image pixels through the scene's homography (``Homography.world_to_pixels``);
a scene without a reference image or homography is drawn in metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from evaluate.paper import paper_numbers
from evaluate.types import EpisodeRecord, EpisodeSpec, PolicyEntry
from factory.sources.homography import Homography


@dataclass(frozen=True)
class SceneView:
    """How to draw a scene.

    Attributes:
        name: scene name.
        image: (H, W, 3) float RGB reference frame, or None.
        homography: pixels <-> metres, or None (then everything is drawn in metres).
        obstacles: polygons that block walking, (K, 2) metres.
        bounds_m: (xmin, xmax, ymin, ymax), metres.
    """

    name: str
    image: np.ndarray | None
    homography: Homography | None
    obstacles: tuple[np.ndarray, ...]
    bounds_m: tuple[float, float, float, float]

    @property
    def on_image(self) -> bool:
        return self.image is not None and self.homography is not None

    def to_view(self, xy_m: np.ndarray) -> np.ndarray:
        """(N, 2) metres -> (N, 2) drawing coordinates (image column, row; or metres)."""
        xy = np.asarray(xy_m, float).reshape(-1, 2)
        return self.homography.world_to_pixels(xy) if self.on_image else xy


def _background(ax: plt.Axes, view: SceneView) -> None:
    if view.on_image:
        ax.imshow(view.image)
        ax.set_axis_off()
    else:
        for poly in view.obstacles:
            ring = np.vstack([poly, poly[:1]])
            ax.fill(ring[:, 0], ring[:, 1], color="0.7")
        xmin, xmax, ymin, ymax = view.bounds_m
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")


def trajectories_figure(
    path: Path, view: SceneView, episodes: Sequence[EpisodeSpec], records: Sequence[EpisodeRecord],
    labels: Sequence[str],
) -> None:
    """One panel per policy: its paths (green = success, red = otherwise) over the GT (white dashed)."""
    ids = {e.index for e in episodes if e.scene == view.name}
    cols = min(3, len(labels))
    rows = math.ceil(len(labels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 4.6 * rows), dpi=90, squeeze=False)
    for ax, label in zip(axes.ravel(), labels):
        _background(ax, view)
        for e in episodes:
            if e.index in ids:
                gt = view.to_view(e.gt_positions_m)
                ax.plot(gt[:, 0], gt[:, 1], "--", color="white" if view.on_image else "0.4", lw=0.8)
        for r in records:
            if r.policy == label and r.episode in ids:
                xy = view.to_view(r.positions_m)
                ax.plot(xy[:, 0], xy[:, 1], color="limegreen" if r.metrics.get("success") else "red", lw=1.2)
                ax.plot(xy[0, 0], xy[0, 1], "o", color="yellow", ms=3)
        ax.set_title(f"{view.name}: {label}")
    for ax in axes.ravel()[len(labels):]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


_BARS = (  # (summary key, title); the paper's value is the same key of evaluate.paper.paper_numbers
    ("social_score", "Social score"), ("collisions", "Collisions / episode"), ("success", "Success"),
    ("ade_m", "ADE [m]"), ("fde_m", "FDE [m]"), ("path_length_ratio", "Path length ratio"),
)


def metrics_figure(path: Path, summary: dict[str, dict[str, float]], entries: Sequence[PolicyEntry]) -> None:
    """Bar per policy for the main metrics; black dots: the paper's published value (ablation rows
    for the checkpoint variants other than ``full``)."""
    labels = list(summary)
    rows = sum(e.checkpoint is not None for e in entries)
    papers = {e.label: paper_numbers(e, rows, ablations=True) for e in entries}
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), dpi=90)
    x = np.arange(len(labels))
    for ax, (key, title) in zip(axes.ravel(), _BARS):
        values = [summary[label].get(key, math.nan) for label in labels]
        ax.bar(x, np.nan_to_num(values), color="tab:blue")
        paper = [papers[label].get(key) for label in labels]
        px = [i for i, v in enumerate(paper) if v is not None]
        if px:
            ax.plot(px, [paper[i] for i in px], "ko", label="paper")
            ax.legend(loc="best", fontsize=8)
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
