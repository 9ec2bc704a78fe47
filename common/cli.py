"""Shared behaviour of the entry points: ``factory.run``/``factory.preview``, ``train.run``, ``evaluate.run``
(Hydra apps, :func:`hydra_app`) and the argparse tools ``factory.check``/``factory.stats`` (:func:`interruptible`).

- Bad input (a :class:`~common.errors.FactoryError`): one logged line, exit 2 (:func:`run_job`).
- A config key no schema declares, ``+`` additions included: one line naming it and the closest
  valid key, exit 2, before Hydra writes anything (:class:`ClosedConfig`, the Hydra callback each
  primary config selects with ``override hydra/callbacks: closed``; checked again in each job, which
  covers sweep overrides). Why Hydra lets them through: :func:`common.schemas.check_known_keys`.
- Ctrl-C: one line (``interrupted: re-run the same command to resume``) and exit 130, however deep
  the run was (worker processes ignore SIGINT and are stopped by their parent:
  :mod:`common.processes`).
- ``--help`` lists the app's own config groups and their option files, never the schema nodes
  stored in the ConfigStore (``conf/hydra/help/socnav.yaml`` and the ``socnav.config_groups`` resolver).
"""

from __future__ import annotations

import functools
import logging
import sys
from collections.abc import Callable
from typing import Any, Final, TypeVar

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from common.errors import ConfigError, FactoryError
from common.paths import CONF_DIR
from common.schemas import check_known_keys

T = TypeVar("T")
EXIT_BAD_INPUT: Final = 2
EXIT_INTERRUPTED: Final = 130  # 128 + SIGINT, what a shell reports for a job stopped by Ctrl-C
RESUME_HINT: Final = "interrupted: re-run the same command to resume"


def run_job(job: Callable[[], T], log: logging.Logger) -> T:
    """Run an entry point's work: a :class:`FactoryError` becomes one logged line and exit code 2."""
    try:
        return job()
    except FactoryError as exc:
        log.error("%s", exc)
        sys.exit(EXIT_BAD_INPUT)


def interruptible(main: Callable[[], T], hint: str = RESUME_HINT) -> T:
    """Run ``main``; Ctrl-C anywhere in it prints ``hint`` (one line, stderr) and exits 130."""
    try:
        return main()
    except KeyboardInterrupt:
        # Objects the interrupt cut off half-built (a DataLoader iterator stopped inside its __init__)
        # fail in __del__ as the interpreter exits; that is teardown of an interrupted run, not news.
        sys.unraisablehook = lambda _: None
        sys.stderr.write(f"\n{hint}\n")
        sys.stderr.flush()
        sys.exit(EXIT_INTERRUPTED)


def refuse_unknown_keys(cfg: DictConfig) -> None:
    """One line on stderr and exit 2 if ``cfg`` holds a key no schema declares (:func:`check_known_keys`)."""
    try:
        check_known_keys(cfg)
    except ConfigError as exc:
        sys.stderr.write(f"error: {exc}\n")
        sys.exit(EXIT_BAD_INPUT)


class ClosedConfig(Callback):
    """Hydra callback (``conf/hydra/callbacks/closed.yaml``): checks the composed config before Hydra
    creates its run directory or writes a file, in a single run and before a sweep's first job."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        refuse_unknown_keys(config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        refuse_unknown_keys(config)


def hydra_app(
    config_name: str, register: Callable[[], None], log: logging.Logger, hint: str = RESUME_HINT
) -> Callable[[Callable[[DictConfig], None]], Callable[[], None]]:
    """Decorator making ``task(cfg)`` an entry point over ``conf/<config_name>.yaml`` (see module docstring).

    ``register`` (the app's ``register_configs``) runs at once. The returned ``main()`` is what
    ``python -m`` and the console scripts (``pyproject.toml``) call; Hydra names the job after
    ``task``'s module, as if ``task`` itself were decorated.
    """
    import hydra

    register()

    def decorate(task: Callable[[DictConfig], None]) -> Callable[[], None]:
        @functools.wraps(task)
        def job(cfg: DictConfig) -> None:
            refuse_unknown_keys(cfg)  # a sweep's per-job overrides (the callback saw the base config)
            run_job(lambda: task(cfg), log)

        hydra_main = hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base="1.3")(job)

        def main() -> None:
            interruptible(hydra_main, hint)

        main.__doc__ = task.__doc__
        return main

    return decorate


# ---- resolvers used by conf/ ----------------------------------------------------------------------


def _first_set(*values: Any) -> Any:
    """``${socnav.first_set:${out_dir},outputs/train/...}``: the first value that is not null."""
    return next((v for v in values if v is not None), None)


def _config_groups(*, _root_: DictConfig) -> str:
    """The ``--help`` list of this app's config groups: those its primary config's defaults list selects
    and those its schema has a key for (``scene``, added with ``+scene=NAME``), each with its option
    files (``conf/<group>/*.yaml``; the ``schema`` nodes live in the ConfigStore and are not listed)."""
    name = _root_.hydra.job.config_name
    defaults = yaml.safe_load((CONF_DIR / f"{name}.yaml").read_text()).get("defaults", [])
    groups = {str(next(iter(d))).split()[-1] for d in defaults if isinstance(d, dict)}
    groups |= {str(k) for k in _root_.keys() if k != "hydra" and (CONF_DIR / str(k)).is_dir()}
    lines = []
    for group in sorted(g for g in groups if not g.startswith("hydra") and (CONF_DIR / g).is_dir()):
        options = ", ".join(sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml")))
        lines.append(f"{group}: {options}")
    return "\n".join(lines)


OmegaConf.register_new_resolver("socnav.first_set", _first_set, replace=True)
OmegaConf.register_new_resolver("socnav.config_groups", _config_groups, replace=True)
