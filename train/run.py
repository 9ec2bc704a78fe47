"""``python -m train.run [-m experiment=full,noAux,T1,halfPreTrain,noPreTrain] [preset=cpu|paper]`` (console
script ``socnav-train``).

Thin Hydra entry point over :func:`train.trainer.train`. Under ``torchrun`` every rank runs this;
rank 0's run directory is used by all (pass ``out_dir=...`` so they also share Hydra's logs: the run
directory is ``out_dir`` when it is given, ``conf/train.yaml``).
"""

from __future__ import annotations

import os

# Before torch loads OpenMP: on a shared machine (or with CPU steal) a descheduled OpenMP thread makes
# the others spin at every barrier. Measured here under load 4-5: 2 threads 9 windows/s by default,
# 53 with PASSIVE waiting (1 thread: 38). An explicit setting in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import logging  # noqa: E402

from omegaconf import DictConfig  # noqa: E402

from common.cli import hydra_app  # noqa: E402
from train.config import register_configs  # noqa: E402

log = logging.getLogger("train.run")


@hydra_app("train", register_configs, log)
def main(cfg: DictConfig) -> None:
    """Train (or resume, or report "already complete") and log the run's summary."""
    from train.trainer import train

    log.info("%s", train(cfg).summary())


if __name__ == "__main__":
    main()
