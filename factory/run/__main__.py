"""``python -m factory.run +scene=hotel workers=2``: render a scene's pedestrians into shards.

Thin Hydra entry point over :func:`factory.run.pipeline.run_factory`.
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from common.cli import run_job
from common.paths import CONF_DIR
from factory.config import register_configs

log = logging.getLogger("factory.run")
register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="factory", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from factory.run.pipeline import run_factory

    report = run_job(lambda: run_factory(cfg), log)
    log.info("%s", report.summary())


if __name__ == "__main__":
    main()
