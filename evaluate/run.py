"""``python -m evaluate.run policies=[orca,sfm,gt,cv]`` (console script ``socnav-evaluate``): closed-loop
evaluation into a report directory.

Thin Hydra entry point over :func:`evaluate.evaluation.run_evaluation`; the report goes to
``out_dir`` (default: ``report/`` inside Hydra's run directory, ``outputs/evaluate/<time>/``). At the
end it logs the headline table (every policy's main metrics with their intervals), then the report's path.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Final

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from common.cli import hydra_app
from evaluate.config import register_configs

log = logging.getLogger("evaluate.run")
# An evaluation does not resume: the same command runs it again from the start.
INTERRUPTED: Final = "interrupted: no report written; re-run the same command to evaluate again"


@hydra_app("evaluate", register_configs, log, hint=INTERRUPTED)
def main(cfg: DictConfig) -> None:
    """Evaluate the configured policies, log their summary lines and the report's path."""
    from evaluate.evaluation import run_evaluation

    out_dir = Path(cfg.out_dir).expanduser().resolve() if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir) / "report"
    result = run_evaluation(cfg, out_dir)
    log.info("%s", result.headline())
    log.info("report: %s (%.1f s)", out_dir / "report.md", result.wall_s)


if __name__ == "__main__":
    main()
