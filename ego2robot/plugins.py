"""Plug-ins for the heavy models: a name in ``params.yaml`` → a factory registered as a
Python entry point.

Groups and what a factory returns (called with that plug-in's ``settings`` dict):

- ``ego2robot.segmenters``: ``segment(frames (n, H, W, 3) uint8, prompt: str, anchor: int)
  → (n, H, W) bool`` person masks for one chunk, propagated from frame ``anchor`` (a
  SAM-3-class video segmenter prompted with ``masks.text_prompt``).
- ``ego2robot.inpainters``: a :class:`ego2robot.visual.removal.fill.VideoInpainter`.
- ``ego2robot.depth_models``: a :class:`ego2robot.visual.depth.DepthModel`.
- ``ego2robot.hand_estimators``: ``estimate(rgb (H, W, 3) uint8) → list[Detection]``
  (:class:`ego2robot.hands.detection.Detection`: 21 image keypoints, the person's
  left/right, a score, the metric wrist-relative shape) for frames given in order — a
  WiLoR-class estimator.

A package registers one in its ``pyproject.toml``, e.g.::

    [project.entry-points."ego2robot.inpainters"]
    propainter = "my_package.propainter:make_inpainter"

A name that is neither ``builtin`` nor registered is a :class:`ConfigError` — never a
silent fall back to the built-in.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from ego2robot.errors import ConfigError

GROUPS = ("ego2robot.segmenters", "ego2robot.inpainters", "ego2robot.depth_models", "ego2robot.hand_estimators")


def available(group: str) -> list[str]:
    """Names registered in ``group``."""
    return sorted(ep.name for ep in entry_points(group=group))


def load_factory(group: str, name: str, key: str) -> Callable[[dict[str, Any]], Any]:
    """The factory registered as ``name`` in ``group``; ``key`` is the params key to blame."""
    if group not in GROUPS:
        raise ValueError(f"unknown plug-in group {group!r}")
    for ep in entry_points(group=group):
        if ep.name == name:
            try:
                return ep.load()
            except Exception as exc:  # a broken plug-in package: say which and why
                raise ConfigError(key, f"plug-in {name!r} failed to load: {type(exc).__name__}: {exc}") from exc
    raise ConfigError(
        key, f"no plug-in {name!r} registered in {group} (have: builtin, {', '.join(available(group)) or 'none'})"
    )


def make(group: str, name: str, settings_by_name: dict[str, Any], key: str) -> Any:
    """Instantiate plug-in ``name`` with its entry of ``settings_by_name``."""
    factory = load_factory(group, name, key)
    return factory(dict((settings_by_name or {}).get(name) or {}))
