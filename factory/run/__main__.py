"""``python -m factory.run +scene=hotel workers=2`` (console script ``socnav-factory``): render a scene's
pedestrians into shards.

Thin Hydra entry point over :func:`factory.run.pipeline.run_factory` (:func:`common.cli.hydra_app`).
"""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from common.cli import hydra_app
from factory.config import register_configs

log = logging.getLogger("factory.run")


@hydra_app("factory", register_configs, log)
def main(cfg: DictConfig) -> None:
    """Render the configured scene into ``out_dir`` and log the run's summary."""
    from factory.run.pipeline import run_factory

    log.info("%s", run_factory(cfg).summary())


if __name__ == "__main__":
    main()
