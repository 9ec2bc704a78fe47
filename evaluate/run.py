"""``python -m evaluate.run policies=[orca,sfm,gt,cv]``: closed-loop evaluation into a report directory.

Thin Hydra entry point over :func:`evaluate.evaluation.run_evaluation`; the report goes to
``out_dir`` (default: ``report/`` inside Hydra's run directory, ``outputs/evaluate/<time>/``). At the
end it logs the headline table (every policy's main metrics with their intervals), then the report's path.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from common.cli import run_job
from common.paths import CONF_DIR
from evaluate.config import register_configs

log = logging.getLogger("evaluate.run")
register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from evaluate.evaluation import run_evaluation

    out_dir = Path(cfg.out_dir).expanduser().resolve() if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir) / "report"
    result = run_job(lambda: run_evaluation(cfg, out_dir), log)
    log.info("%s", result.headline())
    log.info("report: %s (%.1f s)", out_dir / "report.md", result.wall_s)


if __name__ == "__main__":
    main()
