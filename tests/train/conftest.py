"""Hand-built factory datasets whose every value says where it came from, and a tiny trainer config.

Depth frame ``i`` of pedestrian ``ped`` is filled with ``code_mm(ped, i)`` millimetres, except
one pixel at ``CLOSE_MM`` on every third frame (so ``min_depth_m`` varies); velocities and
positions are affine in ``(ped, i)``. Shards are written with the factory's own writer code
(:func:`factory.dataset.samples.encode_sample`, :class:`factory.dataset.shards.ShardFile`,
:func:`factory.dataset.manifest.build_manifest`), so the files are exactly what a factory run produces.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
import pytest
import torch
from omegaconf import DictConfig

from common.hashing import sha256_file
from common.paths import compose_config
from factory.dataset.manifest import MANIFEST_NAME, build_manifest, manifest_bytes
from factory.dataset.samples import SCHEMA_VERSION, SampleMeta, encode_sample, sample_key
from factory.dataset.shards import ShardFile, write_atomic
from train.config import register_configs

WIDTH_PX: Final = 32
HEIGHT_PX: Final = 24
MAX_RANGE_M: Final = 7.0
CLOSE_MM: Final = 300  # the near pixel of every third frame (< beta_m = 0.5 m)
SCENE: Final = "tiny"

# Shrinks the real conf/train.yaml to seconds: tiny network, native 32x24 input, no workers. Keys the
# experiments set (data.frames, model.depth_head, loss.k, stages.pretrain.*) are left alone: command-line
# overrides would beat the experiment overlays.
TINY_TRAIN: Final = [
    "model.conv_channels=[4,8]", "model.conv_kernels=[3,3]", "model.conv_strides=[2,2]", "model.pool_grid=[2,2]",
    "model.frame_mlp=[16]", "model.pos_mlp=[8]", "model.lstm_hidden=16", "model.velocity_mlp=[16]",
    "model.decoder_channels=[8,4]", "data.input_width_px=null", "data.input_height_px=null",
    "data.train_stride=1", "data.val_stride=1", "data.batch_size=4", "data.workers=0", "data.shuffle_pool=4",
    "data.val_fraction=0.25", "stages.pretrain.epochs=1", "stages.finetune.epochs=1",
    "progress=false", "log_every=1", "threads=1",
]


def code_mm(ped: int, i: int) -> int:
    """The depth value identifying frame ``i`` of pedestrian ``ped`` (mm, < 7000)."""
    return 1000 + 200 * ped + 10 * i


def velocity_of(ped: int, i: int) -> tuple[float, float]:
    return (ped + 0.01 * i, -0.02 * i)


def heading_of(ped: int, i: int) -> float:
    """Body yaw of frame ``i`` (radians; turns with ``i`` so ego coordinates differ from world ones)."""
    return 0.5 * ped - 0.1 * i


def trajectory(
    source: str, split: str, ped: int, n_frames: int, first_frame: int, hw: tuple[int, int] = (HEIGHT_PX, WIDTH_PX),
    scene: str = SCENE,
) -> tuple[str, dict[str, bytes]]:
    """One hand-built trajectory sample ``(key, payloads)`` with (height, width) ``hw`` frames."""
    depth = np.empty((n_frames, *hw), dtype=np.uint16)
    for i in range(n_frames):
        depth[i] = code_mm(ped, i)
        if i % 3 == 0:
            depth[i, hw[0] - 1, 0] = CLOSE_MM
    vel = [velocity_of(ped, i) for i in range(n_frames)]
    frames = list(range(first_frame, first_frame + n_frames))
    meta: dict[str, Any] = {
        "schema": SCHEMA_VERSION, "scene": scene, "source": source, "split": split, "ped_id": ped, "group_id": -1,
        "goal_m": [5.0 + ped, -2.0], "outcome": "replayed" if source == "real" else "goal", "rate_hz": 10.0,
        "n_frames": n_frames, "width_px": hw[1], "height_px": hw[0], "hfov_deg": 135.0,
        "max_range_m": MAX_RANGE_M, "eye_height_m": 1.6, "frame": frames, "t_s": [f / 10.0 for f in frames],
        "x_m": [0.1 * i - ped for i in range(n_frames)], "y_m": [0.05 * i + ped for i in range(n_frames)],
        "vx_mps": [v[0] for v in vel], "vy_mps": [v[1] for v in vel], "heading_rad": [heading_of(ped, i) for i in range(n_frames)],
        "min_depth_m": [float(depth[i].min()) / 1000.0 for i in range(n_frames)],
    }
    return sample_key(scene, source, ped), encode_sample(SampleMeta.from_dict(meta), depth, png_compression=1)


def write_dataset(
    out_dir: Path, shards: Sequence[tuple[str, str, Sequence[tuple[int, int]]]],
    hw: tuple[int, int] = (HEIGHT_PX, WIDTH_PX), scene: str = SCENE,
) -> Path:
    """Write shards ``[(source, split, [(ped, n_frames), ...]), ...]`` and a manifest into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    entries, counters = [], {}
    for source, split, peds in shards:
        k = counters.get((source, split), 0)
        counters[(source, split)] = k + 1
        name = f"{scene}-{source}-{split}-{k:06d}.tar"
        shard = ShardFile(out_dir / name)
        for ped, n in peds:
            shard.write_sample(*trajectory(source, split, ped, n, 100 * ped, hw, scene))
        shard.commit()
        path = out_dir / name
        entries.append({"name": name, "scene": scene, "source": source, "split": split, "samples": len(peds),
                        "frames": sum(n for _, n in peds), "bytes": path.stat().st_size, "sha256": sha256_file(path)})
    config = {"scene": {"name": scene}, "camera": {"width_px": hw[1], "height_px": hw[0], "hfov_deg": 135.0,
                                                   "eye_height_m": 1.6, "max_range_m": MAX_RANGE_M}, "seed": 0,
              "test_fraction": 0.1}
    write_atomic(out_dir / MANIFEST_NAME, manifest_bytes(build_manifest(config, {}, entries, {})))
    return out_dir


REAL_LAYOUT: Final = (
    ("real", "train", [(1, 6), (2, 3), (3, 9)]),
    ("real", "train", [(4, 2), (5, 7), (6, 5), (7, 8)]),
    ("real", "test", [(8, 6)]),
)
SYNTHETIC_LAYOUT: Final = (("synthetic", "train", [(p, 6 + p % 4) for p in range(20, 36)]),)


@pytest.fixture(scope="session")
def tiny_root(tmp_path_factory) -> Path:
    """A ``data.root`` holding ``tiny-real`` (2 train shards + a test shard) and ``tiny-synthetic``."""
    root = tmp_path_factory.mktemp("datasets")
    write_dataset(root / "tiny-real", REAL_LAYOUT)
    write_dataset(root / "tiny-synthetic", SYNTHETIC_LAYOUT)
    return root


@pytest.fixture(autouse=True)
def one_thread():
    """Torch on one thread in every test here (tiny models run ~15x faster than on 2 contended threads)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def compose_train(overrides: Sequence[str]) -> DictConfig:
    """The real ``conf/train.yaml`` with overrides (as on the command line)."""
    register_configs()
    return compose_config("train", overrides)


@pytest.fixture
def train_cfg(tiny_root: Path, tmp_path: Path) -> Callable[..., DictConfig]:
    """``train_cfg("experiment=noAux", ...)``: tiny config on the tiny datasets, output in tmp_path/run."""

    def make(*overrides: str) -> DictConfig:
        return compose_train([
            *TINY_TRAIN, f"data.root={tiny_root}", "stages.pretrain.datasets=[tiny-synthetic]",
            "stages.finetune.datasets=[tiny-real]", f"out_dir={tmp_path / 'run'}", *overrides,
        ])

    return make
