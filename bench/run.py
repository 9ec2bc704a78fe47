"""``python -m bench.run``: run benchmarks and rewrite their sections of BENCHMARKS.md.

    python -m bench.run                               # every benchmark but full (synthetic, loader, train, evaluate...)
    python -m bench.run --only hotel crowd --hotel-units 12
    python -m bench.run --only full                   # full Hotel + ETH runs (minutes)
    python -m bench.run --only synthetic              # 3,000 synthetic agents simulated on eth and hotel
    python -m bench.run --quick --out /tmp/b.md       # tiny sizes, a few seconds (smoke test)
    python -m bench.run --only trainer --trainer-data-root outputs/datasets   # trainer vs --trainer-baseline
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from bench import pending
from bench.machine import format_load, load_average, machine
from bench.report import Section, write_sections
from common.paths import REPO_ROOT

log = logging.getLogger("bench.run")
DEFAULT = ("hotel", "crowd", "scaling", "synthetic", "loader", "train", "evaluate")
CHOICES = (*DEFAULT, "full", "trainer")
QUICK_CAMERA = ("camera.width_px=64", "camera.height_px=48")


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m bench.run", description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=CHOICES, default=list(DEFAULT), help="benchmarks to run")
    parser.add_argument("--quick", action="store_true", help="tiny sizes (64x48, a few frames): a smoke test")
    parser.add_argument("--hotel-units", type=int, default=6, help="Hotel work units (8 pedestrians each)")
    parser.add_argument("--crowd-agents", type=int, default=180, help="walkers in the dense crowd")
    parser.add_argument("--crowd-frames", type=int, default=60, help="frames of the dense crowd (10 Hz)")
    parser.add_argument("--crowd-side", type=float, default=14.0, help="side of the crowd's square, metres")
    parser.add_argument("--scaling-pedestrians", type=int, default=None,
                        help="Hotel pedestrians of the scaling slice (default: all of them, the README's main run)")
    parser.add_argument("--synthetic-trajectories", type=int, default=3000, help="synthetic agents per scene")
    parser.add_argument("--synthetic-scenes", nargs="+", default=["eth", "hotel"], help="scenes of the synthetic run")
    parser.add_argument("--full-scenes", nargs="+", default=["hotel", "eth"], help="scenes of the full runs")
    parser.add_argument("--workers", type=int, default=2, help="workers of the full runs")
    parser.add_argument("--trainer-baseline", default="195ab7c", help="revision the trainer is compared with")
    parser.add_argument("--trainer-data-root", type=Path, default=REPO_ROOT / "outputs" / "datasets",
                        help="where hotel-real and eth-real are (factory runs' default out_dir names)")
    parser.add_argument("--trainer-trajectories", type=int, default=150, help="fine-tuning budget of each run")
    parser.add_argument("--trainer-rounds", type=int, default=2, help="baseline/current pairs")
    parser.add_argument("--trainer-layouts", default="1x2",
                        help="comma-separated PxT (processes x threads), e.g. 1x2,2x1 (P > 1 runs torchrun DDP)")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "BENCHMARKS.md", help="markdown file to update")
    parser.add_argument("--no-write", action="store_true", help="print the sections instead of writing them")
    return parser.parse_args(argv)


def benchmarks(args: argparse.Namespace) -> dict[str, Callable[[], Section]]:
    """Name -> function() -> Section, sized by the arguments."""
    from bench import render, scaling, synthetic, trainer, workloads

    camera = list(QUICK_CAMERA) if args.quick else []
    hotel_units = 1 if args.quick else args.hotel_units
    agents, frames, viewers = (12, 4, 8) if args.quick else (args.crowd_agents, args.crowd_frames, 16)
    side = 6.0 if args.quick else args.crowd_side
    peds = 4 if args.quick else args.scaling_pedestrians
    trajectories = 20 if args.quick else args.synthetic_trajectories
    select = [] if peds is None else [f"select.max_pedestrians={peds}"]
    slice_overrides = ["+scene=hotel", *select, *camera] + (["unit_size=2"] if args.quick else [])

    def hotel() -> Section:
        work = workloads.scene_replay("hotel", hotel_units, camera, shortest=args.quick)
        return render.section("hotel", work, render.compare(work))

    def crowd() -> Section:
        work = workloads.dense_crowd(agents, frames, viewers, side, camera)
        return render.section("crowd", work, render.compare(work))

    table: dict[str, Callable[[], Section]] = {
        "hotel": hotel,
        "crowd": crowd,
        "scaling": lambda: scaling.scaling_section(slice_overrides),
        "synthetic": lambda: synthetic.synthetic_section(args.synthetic_scenes, trajectories),
        "full": lambda: scaling.full_section(args.full_scenes, args.workers, camera),
        "trainer": lambda: trainer.trainer_section(args.trainer_baseline, args.trainer_data_root.resolve(),
                                                   args.trainer_trajectories, args.trainer_rounds,
                                                   tuple(args.trainer_layouts.split(","))),
    }
    for entry in pending.ENTRIES:
        table[entry.name] = lambda e=entry: pending.section(e, args.quick)
    return table


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("factory").setLevel(logging.WARNING)
    raw = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(raw)
    command = " ".join(["python -m bench.run", *(shlex.quote(a) for a in raw)])
    table, sections = benchmarks(args), []
    for name in args.only:
        before, where = load_average(), machine()
        log.info("running %s", name)
        section = table[name]()
        header = [f"Command: `{command}`", "", f"Machine: {where.describe()}; {format_load(before, load_average())}.", ""]
        sections.append(Section(section.name, section.title, (*header, *section.body)))
    if args.no_write:
        print("\n\n".join(s.markdown() for s in sections))
    else:
        write_sections(args.out, sections)
        log.info("wrote %s", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
