"""Every preset and experiment overlay composes into a valid training config (a broken overlay fails here,
not hours into a sweep)."""

from __future__ import annotations

import pytest

from common.paths import CONF_DIR
from train.bench import compose_train
from train.config import validate_train_config

PRESETS = sorted(p.stem for p in (CONF_DIR / "preset").glob("*.yaml"))
EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_preset_and_experiment_composes(preset: str, experiment: str) -> None:
    cfg = compose_train([f"preset={preset}", f"experiment={experiment}"])
    validate_train_config(cfg)
    assert cfg.stages.finetune.epochs >= 1


def test_the_learning_curve_budgets_grow() -> None:
    budgets = [compose_train([f"preset={p}"]).stages.pretrain for p in ("cpu_200", "cpu", "cpu_2k", "cpu_all")]
    sizes = [b.max_trajectories for b in budgets]
    assert sizes[:3] == [200, 600, 2000] and sizes[3] is None  # None: every synthetic trajectory
    assert [b.epochs for b in budgets] == [1, 1, 2, 2]
