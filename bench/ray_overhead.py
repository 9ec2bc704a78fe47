"""Factory frames/s with ``executor=ray`` vs ``executor=local``: same slice, same CPUs, interleaved.

``python -m bench.ray_overhead [--rounds 2] [--cpus 2] [overrides ...]`` runs ``run_factory`` on the
slice as local, ray, local, ray, ... (the machine is shared: interleaving spreads the load over
both) and prints a markdown section: every run's wall time and frames/s, the mean of each
executor, Ray's overhead, and whether every run wrote the same bytes.

The Ray instance (``num_cpus = --cpus``) is started once before the first run, as a cluster would
already be running; its start-up time is reported on its own line. Each run includes everything
else a user waits for, for both executors: worker processes or actors starting and building their
worlds, rendering, shard assembly and the manifest.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import logging
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import factory.run.pipeline
from bench.machine import format_load, load_average, machine
from bench.report import Section, table
from bench.workloads import compose_config
from factory.config import RayConfig
from factory.run.executors_ray import import_ray, run_ray
from factory.run.pipeline import FactoryReport, run_factory

log = logging.getLogger("bench.ray_overhead")
# The workload: 40 Hotel pedestrians at the paper's 320x240 (CameraSpec's defaults).
DEFAULT_OVERRIDES: Final = ("+scene=hotel", "select.max_pedestrians=40")
TARGET_OVERHEAD: Final = 0.10  # issue 8: Ray's overhead should be <= 10%


@dataclass(frozen=True)
class Run:
    """One ``run_factory`` call: executor, report, sha256 over every file it wrote (names and bytes)."""

    executor: str
    report: FactoryReport
    digest: str

    @property
    def fps(self) -> float:
        return self.report.frames_per_s


def dataset_digest(out_dir: Path) -> str:
    """sha256 over the names and bytes of every file in ``out_dir`` (shards and manifest)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in out_dir.iterdir() if p.is_file()):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


@contextlib.contextmanager
def _ray_executor() -> Iterator[list[str]]:
    """Overrides that select Ray; until ``executor`` is a config key, the pipeline's hook is swapped."""
    if "executor" in compose_config([]):
        yield ["executor=ray"]
        return

    def on_ray(spec, units, partial_dir, _workers):  # run_local's signature
        return run_ray(spec, units, partial_dir, RayConfig())

    saved, factory.run.pipeline.run_local = factory.run.pipeline.run_local, on_ray
    try:
        yield []
    finally:
        factory.run.pipeline.run_local = saved


def factory_run(overrides: Sequence[str], executor: str, cpus: int) -> Run:
    """``run_factory`` with ``executor`` on ``cpus`` CPUs into a fresh temporary out_dir."""
    with tempfile.TemporaryDirectory(prefix="bench-ray-") as tmp:
        out = Path(tmp) / "ds"
        common = [*overrides, f"out_dir={out}", "progress=false"]
        if executor == "local":
            report = run_factory(compose_config([*common, f"workers={cpus}"]))
        else:
            with _ray_executor() as extra:
                report = run_factory(compose_config([*common, *extra]))
        run = Run(executor, report, dataset_digest(out))
    log.info("%s: %d frames in %.1f s (%.1f frames/s)", executor, report.rendered_frames, report.wall_s, run.fps)
    return run


def measure(overrides: Sequence[str], rounds: int, cpus: int) -> tuple[list[Run], float]:
    """Interleaved runs (local, ray) x ``rounds``; returns them and the Ray start-up time in s."""
    ray = import_ray()
    started = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False)
    init_s = time.perf_counter() - started
    try:
        runs = [factory_run(overrides, executor, cpus) for _ in range(rounds) for executor in ("local", "ray")]
    finally:
        ray.shutdown()
    return runs, init_s


def ray_overhead_section(overrides: Sequence[str], rounds: int = 2, cpus: int = 2) -> Section:
    """Markdown section of :func:`measure`'s runs."""
    runs, init_s = measure(overrides, rounds, cpus)
    rows = [[i + 1, r.executor, r.report.rendered_frames, r.report.wall_s, r.fps] for i, r in enumerate(runs)]
    fps = {e: [r.fps for r in runs if r.executor == e] for e in ("local", "ray")}
    mean = {e: statistics.mean(v) for e, v in fps.items()}
    median = {e: statistics.median(v) for e, v in fps.items()}
    overhead = mean["local"] / mean["ray"] - 1.0  # extra wall time per frame with Ray
    identical = len({r.digest for r in runs}) == 1
    body = [f"Slice: `{' '.join(overrides)}`; `workers={cpus}` (local) vs a {cpus}-CPU local Ray instance "
            f"(one actor per CPU); runs interleaved.", ""]
    body += table(["#", "executor", "frames", "wall s", "frames/s"], rows)
    kb_per_frame = runs[0].report.bytes / max(runs[0].report.frames, 1) / 1e3
    body += ["", f"Mean frames/s: local {mean['local']:.1f}, ray {mean['ray']:.1f} (medians {median['local']:.1f}, "
             f"{median['ray']:.1f}); Ray overhead {100 * overhead:+.1f}% of wall time per frame "
             f"(target <= {100 * TARGET_OVERHEAD:.0f}%; negative = Ray was faster).",
             f"Dataset: {runs[0].report.bytes / 1e6:.1f} MB, {kb_per_frame:.1f} KB/frame.",
             f"Every run wrote the same bytes: {'yes' if identical else 'NO'}.",
             f"Ray start-up (`ray.init`, local instance, not in the runs above): {init_s:.1f} s."]
    return Section("ray_overhead", "Factory on Ray vs the local process pool", tuple(body))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.ray_overhead", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="(local, ray) pairs to run")
    parser.add_argument("--cpus", type=int, default=2, help="local workers = Ray CPUs")
    parser.add_argument("overrides", nargs="*", default=list(DEFAULT_OVERRIDES), help="factory config overrides")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("factory").setLevel(logging.WARNING)
    before, where = load_average(), machine()
    section = ray_overhead_section(args.overrides, args.rounds, args.cpus)
    header = (f"Command: `python -m bench.ray_overhead {' '.join(argv if argv is not None else sys.argv[1:])}`", "",
              f"Machine: {where.describe()}; {format_load(before, load_average())}.", "")
    print(Section(section.name, section.title, (*header, *section.body)).markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
