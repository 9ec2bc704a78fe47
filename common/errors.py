"""User-facing errors: one line that names the file, line or setting at fault.

Library code raises :class:`FactoryError` (or a subclass) for bad input; entry points catch it,
log the one-line message and exit non-zero. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class FactoryError(Exception):
    """Bad input or configuration, reported to the user as a single line."""


class InputFileError(FactoryError):
    """A data file is missing, unreadable or malformed.

    Args:
        path: the file at fault.
        problem: what is wrong with it.
        line: 1-based line number, when the problem is on one line.
    """

    def __init__(self, path: str | Path, problem: str, line: int | None = None) -> None:
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {problem}")
        self.path = Path(path)
        self.line = line


class ConfigError(FactoryError):
    """A configuration value is invalid.

    Args:
        key: dotted config key, e.g. ``camera.hfov_deg``.
        problem: what is wrong with its value.
    """

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"config '{key}': {problem}")
        self.key = key
        self.problem = problem
