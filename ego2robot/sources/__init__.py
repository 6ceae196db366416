"""Dataset adapters: each turns one source's files into standard episode folders.

An adapter module provides ``list_episodes(cfg) -> list[str]``,
``ingest(cfg, source, episode, out_dir)`` and, for sources read from files,
``episode_files(cfg) -> {episode: [files ingest reads]}``. ``cfg`` is the source's entry of
``params.yaml``'s ``sources`` section. Adapters that read files also name the layouts they
look for in ``LAYOUTS`` (used by the empty-source error).

A source whose listing is empty is an error (:class:`~ego2robot.errors.EmptySourceError`)
unless its entry sets ``allow_empty: true``: a mistyped path or an unexpected layout
must not give a green run with no output.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType
from typing import Any

from ego2robot.errors import ConfigError, EmptySourceError

# Adapters that exist in this version of the package; the schema names the full set.
ADAPTERS = {
    "synthetic": "ego2robot.sources.synthetic",
    "folder": "ego2robot.sources.folder",
    "egodex": "ego2robot.sources.egodex",
    "vitra": "ego2robot.sources.vitra",
    "egoverse": "ego2robot.sources.egoverse",
    "video": "ego2robot.sources.video",
}


def adapter(name: str, source: str = "?") -> ModuleType:
    """The adapter module for ``sources.<source>.adapter: name``."""
    if name not in ADAPTERS:
        raise ConfigError(
            f"sources.{source}.adapter",
            f"adapter {name!r} is not available in this version (available: {sorted(ADAPTERS)})",
        )
    return importlib.import_module(ADAPTERS[name])


def is_path_b(cfg: dict[str, Any]) -> bool:
    """Whether a source's episodes come from the Path B ``segment`` checkpoint."""
    return cfg["adapter"] == "video"


def _non_empty(source: str, cfg: dict[str, Any], module: ModuleType, names: list[str]) -> list[str]:
    if not names and not cfg.get("allow_empty", False) and hasattr(module, "LAYOUTS"):
        raise EmptySourceError(source, cfg["adapter"], str(cfg.get("path")), tuple(module.LAYOUTS))
    return names


def list_videos(source: str, cfg: dict[str, Any]) -> list[str]:
    """Video ids of a Path B source (an error when there are none, see the module doc)."""
    module = adapter(cfg["adapter"], source)
    return _non_empty(source, cfg, module, module.list_videos(cfg))


def list_episodes(source: str, cfg: dict[str, Any]) -> list[str]:
    """Episode ids of one enabled source (an error when a Path A source has none)."""
    module = adapter(cfg["adapter"], source)
    names = module.list_episodes(cfg)
    return names if is_path_b(cfg) else _non_empty(source, cfg, module, names)


def episode_files(source: str, cfg: dict[str, Any]) -> dict[str, list[Path]]:
    """Per episode of a Path A source, the dataset files its ingest reads, from one listing
    of the source: the ingest jobs' inputs, so that a changed file reruns exactly the
    episodes it feeds (empty for the generated synthetic source, which depends on params)."""
    module = adapter(cfg["adapter"], source)
    return module.episode_files(cfg) if hasattr(module, "episode_files") else {}
