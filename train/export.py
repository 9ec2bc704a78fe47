"""``python -m train.export <policy.pt> <out.pt>``: the part of a checkpoint that acts, for sharing.

Head 2 (the next-depth decoder) shapes training only: the velocity never depends on it. The
exported checkpoint keeps everything else (the same weights of the frame encoder, position MLP, LSTM
and velocity head, inputs, normaliser, config, the datasets it saw) and drops the decoder's weights
(~45% of the parameters at 80x60) and any optimiser state, so its velocities are bit-identical to
the original's and it loads anywhere a checkpoint does (``read_checkpoint``, the evaluator).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from common.errors import FactoryError
from train.checkpoint import Checkpoint, read_checkpoint, save_checkpoint

DEPTH_HEAD_PREFIX = "depth_head."


def export_policy(ckpt: Checkpoint) -> Checkpoint:
    """``ckpt`` without head 2 and optimiser state (``model_spec.depth_head`` becomes False)."""
    weights = {k: v for k, v in ckpt.model.items() if not k.startswith(DEPTH_HEAD_PREFIX)}
    progress = {**ckpt.progress, "exported_from_depth_head": ckpt.model_spec.depth_head}
    return replace(ckpt, model_spec=replace(ckpt.model_spec, depth_head=False), model=weights, optimizer=None,
                   scaler=None, progress=progress)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.export", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="a trained checkpoint (e.g. <run>/checkpoints/policy.pt)")
    parser.add_argument("out", type=Path, help="where to write the exported checkpoint")
    args = parser.parse_args(argv)
    try:
        exported = export_policy(read_checkpoint(args.checkpoint))
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    save_checkpoint(args.out, exported)
    kept = sum(v.numel() for v in exported.model.values())
    sys.stdout.write(f"wrote {args.out} ({kept:,} parameters, {args.out.stat().st_size / 1e6:.1f} MB)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
