"""``python -m train.run [-m experiment=full,noAux,T1,halfPreTrain,noPreTrain] [preset=cpu|paper]``.

Thin Hydra entry point over :func:`train.trainer.train`. Under ``torchrun`` every rank runs this;
rank 0's run directory is used by all (pass ``hydra.run.dir=...`` so they also share Hydra's logs).
"""

from __future__ import annotations

import os

# Before torch loads OpenMP: on a shared machine (or with CPU steal) a descheduled OpenMP thread makes
# the others spin at every barrier. Measured here under load 4-5: 2 threads 9 windows/s by default,
# 53 with PASSIVE waiting (1 thread: 38). An explicit setting in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import logging  # noqa: E402

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from common.cli import run_job  # noqa: E402
from common.paths import CONF_DIR  # noqa: E402
from train.config import register_configs  # noqa: E402

log = logging.getLogger("train.run")
register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from train.trainer import train

    report = run_job(lambda: train(cfg), log)
    log.info("%s", report.summary())


if __name__ == "__main__":
    main()
