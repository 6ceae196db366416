"""Named exception types.

Every error that a user can cause with a file or a setting derives from
:class:`Ego2RobotError`, and its message is one line naming the offending file or key and
what is wrong with it, so a failed Snakemake job's log says exactly what to fix.
"""

from __future__ import annotations

from pathlib import Path


class Ego2RobotError(Exception):
    """Base class of the errors this package raises on purpose."""


class InputError(Ego2RobotError):
    """A dataset file is missing, unreadable, or does not hold what its format promises."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class EmptySourceError(InputError):
    """An enabled source's path holds no episode in any layout its adapter reads."""

    def __init__(self, source: str, adapter: str, path: str, layouts: tuple[str, ...]) -> None:
        self.source = source
        self.layouts = layouts
        super().__init__(
            path,
            f"source {source!r} (adapter {adapter}) found no episodes; looked for {' or '.join(layouts)}"
            " (set sources.<name>.allow_empty: true to allow an empty source)",
        )


class ConfigError(Ego2RobotError):
    """A ``params.yaml`` key is missing, misspelt or out of range."""

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        self.problem = problem
        super().__init__(f"params.yaml: {key}: {problem}")


class ShapeError(Ego2RobotError):
    """An array argument has the wrong shape; the message gives expected and actual."""

    def __init__(self, name: str, expected: str, actual: tuple[int, ...]) -> None:
        super().__init__(f"{name}: expected shape {expected}, got {tuple(actual)}")


class VLMError(Ego2RobotError):
    """The VLM endpoint could not give a usable answer (after the configured retries)."""

    def __init__(self, endpoint: str, problem: str) -> None:
        self.endpoint = endpoint
        self.problem = problem
        super().__init__(f"VLM {endpoint}: {problem}")


class StorageError(Ego2RobotError):
    """The object storage the workflow runs on (its default storage provider) cannot be used:
    a missing bucket, refused credentials, a server that does not answer."""

    def __init__(self, query: str, problem: str) -> None:
        self.query = query
        self.problem = problem
        super().__init__(f"storage {query}: {problem}")
