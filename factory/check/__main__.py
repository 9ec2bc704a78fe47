"""``python -m factory.check <dataset dir | manifest.json | URL> [--fast] [--workers N]`` (console script
``socnav-check``): the command line over :func:`factory.check.dataset.check_dataset` (exit 0 clean, 1 problems
found, 2 bad usage, 130 interrupted)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from common.cli import interruptible
from common.errors import FactoryError
from factory.check.dataset import EXIT_OK, EXIT_PROBLEMS, EXIT_USAGE, check_dataset, check_shard


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: check a dataset, print the report; returns the exit status (0, 1 or 2)."""
    parser = argparse.ArgumentParser(prog="python -m factory.check", description="Verify a socnav-factory dataset.")
    parser.add_argument("path", help="dataset directory, its manifest.json or one .tar shard (or an fsspec URL)")
    parser.add_argument("--fast", action="store_true", help="manifest, sizes and sha256 only (no decoding)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="threads decoding depth PNGs or hashing shards (default: one per CPU)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    one_shard = args.path.rstrip("/").endswith(".tar")
    if one_shard and args.fast:
        parser.error("--fast checks a dataset's manifest, sizes and hashes: give the dataset directory")
    try:
        if one_shard:
            report = check_shard(args.path, workers=args.workers)
        else:
            report = check_dataset(args.path, fast=args.fast, progress=True, workers=args.workers)
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_USAGE
    sys.stdout.write(report.text())
    return EXIT_OK if report.ok else EXIT_PROBLEMS


def cli() -> int:
    """Console script ``socnav-check``: :func:`main` on ``sys.argv``; Ctrl-C is one line, exit 130."""
    return interruptible(main, hint="interrupted")


if __name__ == "__main__":
    sys.exit(cli())
