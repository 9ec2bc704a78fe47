"""Throughput of the trainer's two halves, measured apart: the loader alone and the model alone.

    python -m train.bench [--what loader|model|both|cache] [--seconds S] [hydra overrides of conf/train.yaml]
    python -m train.bench data.root=/tmp 'stages.finetune.datasets=[hotel_full]'            # preset=cpu, 80x60
    python -m train.bench data.root=/tmp 'stages.finetune.datasets=[hotel_full]' preset=paper data.workers=2

*Loader*: windows/s delivered by the real DataLoader (shards -> decode -> downscale -> windows
-> batches) for the fine-tuning stage's train split, nothing else running in the process.
*Cache*: loader windows per CPU-second over one epoch, in-process, without the frame cache
(``train.frame_cache``), filling an empty one, and reading the filled one.
*Model*: training windows/s of the trainer's step (forward + backward + clipping + Adam) on real
packed batches of the configured input size, T, batch size and run length, with the trainer's
thread setting (batches read beforehand: no loading timed). The trainer end to end, against an
earlier revision: ``python -m bench.run --only trainer`` (bench/trainer.py). The loader keeps training
input-bound-free when ``loader / model >= 2``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as train.run does (see there), before torch loads

import argparse  # noqa: E402
import itertools  # noqa: E402
import logging  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import torch  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from common.paths import compose_config  # noqa: E402
from train.config import register_configs, validate_train_config  # noqa: E402
from train.data import WindowStream, make_loader, plan_epoch  # noqa: E402
from train.distributed import DistInfo, set_threads  # noqa: E402
from train.frame_cache import FrameCache  # noqa: E402
from train.loop import batch_loss  # noqa: E402
from train.model import DeepSocNav  # noqa: E402
from train.setup import index_run, loss_params, model_spec, normaliser_for, window_spec  # noqa: E402

log = logging.getLogger("train.bench")


def compose_train(overrides: list[str]) -> DictConfig:
    """The real ``conf/train.yaml`` with command-line style overrides."""
    register_configs()
    return compose_config("train", overrides)


def loader_rate(cfg: DictConfig, seconds: float) -> dict[str, Any]:
    """Windows/s of the fine-tuning train loader (first batch excluded: it includes the pool fill)."""
    run = index_run(cfg)
    data = run.stages["finetune"]
    spec = window_spec(cfg, run)
    plan = plan_epoch(data.train, spec, epoch=0, seed=cfg.seed, stride=cfg.data.train_stride, shuffle=True,
                      world_size=1, workers=cfg.data.workers, batch_size=cfg.data.batch_size, drop_last=True)
    stream = WindowStream(plan, 0, spec, normaliser_for(run, None), cfg.data.shuffle_pool, cfg.seed, 0,
                          run_length=cfg.data.run_length)
    loader = make_loader(stream, cfg.data.workers, False, cfg.data.prefetch_batches)
    it = iter(loader)
    start_first = time.perf_counter()
    next(it)
    start = time.perf_counter()
    windows = 0
    for batch in it:
        windows += batch["velocity"].shape[0]
        if time.perf_counter() - start > seconds:
            break
    elapsed = time.perf_counter() - start
    return {"loader_windows_per_s": windows / elapsed, "first_batch_s": start - start_first, "windows": windows,
            "input_hw": run.input_hw, "workers": cfg.data.workers, "train_stride": cfg.data.train_stride}


def cache_rates(cfg: DictConfig) -> dict[str, Any]:
    """Loader windows per CPU-second over one whole epoch of the fine-tuning train split, in this process
    (no workers), without the frame cache, filling an empty one (in a temporary dir), and reading it."""
    run = index_run(cfg)
    data = run.stages["finetune"]
    spec = window_spec(cfg, run)
    plan = plan_epoch(data.train, spec, epoch=0, seed=cfg.seed, stride=cfg.data.train_stride, shuffle=True,
                      world_size=1, workers=0, batch_size=cfg.data.batch_size, drop_last=True)
    results: dict[str, Any] = {"input_hw": run.input_hw, "trajectories": len(data.train)}
    with tempfile.TemporaryDirectory(prefix="bench-frame-cache-") as tmp:
        cache = FrameCache.for_input(run.input_hw, spec.pool, Path(tmp))
        for name, used in (("no_cache", None), ("cold_cache", cache), ("warm_cache", cache)):
            stream = WindowStream(plan, 0, spec, normaliser_for(run, None), cfg.data.shuffle_pool, cfg.seed, 0,
                                  run_length=cfg.data.run_length, cache=used)
            start, windows = time.process_time(), 0
            for batch in stream:
                windows += len(batch["velocity"])
            results[f"{name}_windows_per_cpu_s"] = windows / (time.process_time() - start)
        results["windows"] = windows
        results["cache_bytes"] = sum(f.stat().st_size for f in cache.root.rglob("*.npz"))
    return results


def model_rate(cfg: DictConfig, seconds: float) -> dict[str, Any]:
    """Training windows/s of the trainer's step (forward + backward + clipping + fused Adam) on real packed
    batches of the fine-tuning split, read once beforehand (so no loading is timed; 3 warm-up steps)."""
    threads = set_threads(cfg.threads, DistInfo())
    run = index_run(cfg)
    spec = window_spec(cfg, run)
    plan = plan_epoch(run.stages["finetune"].train, spec, epoch=0, seed=cfg.seed, stride=cfg.data.train_stride,
                      shuffle=True, world_size=1, workers=0, batch_size=cfg.data.batch_size, drop_last=True)
    stream = WindowStream(plan, 0, spec, normaliser_for(run, None), cfg.data.shuffle_pool, cfg.seed, 0,
                          run_length=cfg.data.run_length)
    batches = list(itertools.islice(make_loader(stream, 0, False, cfg.data.prefetch_batches), 16))
    model = DeepSocNav(model_spec(cfg, run))
    opt = torch.optim.Adam(model.parameters(), lr=1e-4, fused=True)
    params = loss_params(cfg, run)
    device = torch.device("cpu")

    def step(batch: dict[str, torch.Tensor]) -> None:
        opt.zero_grad(set_to_none=True)
        batch_loss(model, batch, params, device, amp=False).total.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0, foreach=True)
        opt.step()

    for batch in batches[:3]:
        step(batch)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(batches[steps % len(batches)])
        steps += 1
    elapsed = time.perf_counter() - start
    frames = sum(len(b["frames"]) for b in batches) / len(batches)
    return {"model_windows_per_s": steps * cfg.data.batch_size / elapsed, "steps": steps, "threads": threads,
            "frames": cfg.data.frames, "input_hw": run.input_hw, "depth_head": cfg.model.depth_head,
            "batch_size": cfg.data.batch_size, "run_length": cfg.data.run_length, "frames_per_batch": frames}


def bench_suite_rows(quick: bool) -> list[tuple[str, float, str]]:
    """``python -m bench.run`` rows (bench/pending.py): loader windows/s and training samples/s.

    Renders its own dataset first (a Hotel slice through the real factory, into a temporary dir):
    64 pedestrians at 320x240 read at preset=cpu's 80x60 (``quick``: 6 pedestrians at 64x48, native).
    """
    from factory.config import register_configs as register_factory_configs
    from factory.run.pipeline import run_factory

    peds, seconds = (6, 2.0) if quick else (64, 20.0)
    camera = ["camera.width_px=64", "camera.height_px=48"] if quick else []
    register_factory_configs()
    with tempfile.TemporaryDirectory(prefix="bench-train-") as tmp:
        factory_cfg = compose_config("factory", ["+scene=hotel", f"select.max_pedestrians={peds}", *camera,
                                                 f"out_dir={Path(tmp) / 'hotel-real'}", "progress=false"])
        report = run_factory(factory_cfg)
        size = ["data.input_width_px=null", "data.input_height_px=null"] if quick else []
        cfg = compose_train([f"data.root={tmp}", "stages.finetune.datasets=[hotel-real]", "stages.pretrain.enabled=false",
                             "data.workers=1", "progress=false", *size])
        validate_train_config(cfg)
        loader = loader_rate(cfg, seconds)
        model = model_rate(cfg, seconds)
    h, w = model["input_hw"]
    where = f"Hotel slice, {report.pedestrians} pedestrians, {report.frames} frames, input {w}x{h}, T={model['frames']}"
    return [
        ("loader windows/s", loader["loader_windows_per_s"], f"{where}, 1 loader worker"),
        ("loader / model", loader["loader_windows_per_s"] / model["model_windows_per_s"], "target >= 2 (never input-bound)"),
        ("training samples/s", model["model_windows_per_s"],
         f"{where}, batch {model['batch_size']}, {model['threads']} torch threads, forward + backward + Adam"),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--what", choices=("loader", "model", "both", "cache"), default="both")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cfg = compose_train(list(args.overrides))
    validate_train_config(cfg)
    results: dict[str, Any] = {}
    if args.what in ("loader", "both"):
        results.update(loader_rate(cfg, args.seconds))
    if args.what in ("model", "both"):
        results.update(model_rate(cfg, args.seconds))
    if args.what == "cache":
        results.update(cache_rates(cfg))
    if "loader_windows_per_s" in results and "model_windows_per_s" in results:
        results["loader_over_model"] = results["loader_windows_per_s"] / results["model_windows_per_s"]
    for key, value in results.items():
        log.info("%s: %s", key, f"{value:.2f}" if isinstance(value, float) else value)


if __name__ == "__main__":
    main()
