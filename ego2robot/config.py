"""Parameters: ``params.yaml`` loaded with OmegaConf and validated against the schema.

The workflow (Snakemake) and the ``ego2robot`` command line read the same file through
:func:`resolve`, so ``${...}`` interpolations, overlays and validation behave the same in
both. A validation failure raises :class:`~ego2robot.errors.ConfigError` naming the dotted
key, e.g. ``params.yaml: curation.l2.max_invalid_ratio: 1.5 is greater than the maximum of 1``.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any

import jsonschema
import yaml
from omegaconf import OmegaConf

from ego2robot.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
PARAMS_SCHEMA = REPO_ROOT / "workflow" / "schemas" / "params.schema.yaml"
ROBOTS_DIR = REPO_ROOT / "robots"


# libyaml's parser where PyYAML was built with it (the wheels are): the schema is parsed at
# every Snakemake start, ~0.2 s with the pure-Python parser; the same documents either way.
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@lru_cache(maxsize=4)
def _schema(path: Path) -> dict[str, Any]:
    return yaml.load(path.read_text(), Loader=_SafeLoader)


def _dotted(path: Iterable[Any]) -> str:
    return ".".join(str(p) for p in path) or "<top level>"


def validate(params: dict[str, Any], schema_path: Path = PARAMS_SCHEMA) -> None:
    """Check ``params`` against the schema; raise one :class:`ConfigError` for the first
    problem (sorted by key so the report is stable)."""
    validator = jsonschema.Draft202012Validator(_schema(schema_path))
    errors = sorted(validator.iter_errors(params), key=lambda e: (_dotted(e.absolute_path), e.message))
    if errors:
        error = errors[0]
        key = _dotted(error.absolute_path)
        if error.validator == "additionalProperties":
            extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
            key = _dotted([*error.absolute_path, extra[0]]) if extra else key
            raise ConfigError(key, "unknown key (misspelt?)")
        raise ConfigError(key, error.message)
    _check_robot_selection(params)


def _check_robot_selection(params: dict[str, Any]) -> None:
    use = params["robots"]["use"]
    if isinstance(use, str) and use not in params["robots"]["sets"]:
        raise ConfigError("robots.use", f"no morphology set named {use!r} in robots.sets")


def resolve(config: dict[str, Any]) -> dict[str, Any]:
    """Resolve OmegaConf interpolations in a loaded config, validate it, return plain data."""
    resolved = OmegaConf.to_container(OmegaConf.create(config), resolve=True)
    validate(resolved)
    return resolved


def load_params(path: str | Path = REPO_ROOT / "params.yaml", overlays: Iterable[str | Path] = ()) -> dict[str, Any]:
    """``params.yaml`` merged with overlay files (later wins, key by key), validated."""
    merged = OmegaConf.merge(*(OmegaConf.load(str(p)) for p in (path, *overlays)))
    return resolve(OmegaConf.to_container(merged, resolve=False))


def enabled_sources(params: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The ``sources`` entries with ``enabled: true``."""
    return {name: cfg for name, cfg in params["sources"].items() if cfg.get("enabled", False)}


def morphologies(params: dict[str, Any]) -> list[str]:
    """Morphology names selected by ``robots.use`` (a set name or an explicit list)."""
    use = params["robots"]["use"]
    names = params["robots"]["sets"][use] if isinstance(use, str) else use
    missing = [n for n in names if not (ROBOTS_DIR / f"{n}.yaml").is_file()]
    if missing:
        raise ConfigError("robots.use", f"no robots/<name>.yaml for {missing}")
    return list(names)


@lru_cache(maxsize=32)
def robot_facts(name: str) -> dict[str, Any]:
    """The facts in ``robots/<name>.yaml`` (DOF, stroke, reach, arms, kinematic source)."""
    path = ROBOTS_DIR / f"{name}.yaml"
    facts = yaml.load(path.read_text(), Loader=_SafeLoader)
    jsonschema.validate(facts, _schema(ROBOTS_DIR / "schema.yaml"))
    if facts["name"] != name:
        raise ConfigError(f"robots/{name}.yaml", f"name field says {facts['name']!r}")
    return facts


def with_builtin_segmenter(masks: dict[str, Any], **overrides: Any) -> dict[str, Any]:
    """A copy of the ``masks`` section with the built-in segmenter's settings updated by
    ``overrides``; the caller's section and other segmenters' settings are left as they are."""
    settings = dict(masks.get("settings") or {})
    settings["builtin"] = {**(settings.get("builtin") or {}), **overrides}
    return {**masks, "settings": settings}


def grasp_params(params: dict[str, Any]) -> dict[str, Any]:
    """The keys of the ``action`` section the gripper's width reads (Eq. 1–3), which Path B's
    segment step also computes: passed alone, so that an action filter's edit does not rerun
    the segmentation (``ego2robot.action.trajectory.grasp_settings`` reads them)."""
    return {key: params["action"][key] for key in ("virtual_fingertip", "min_width_m", "min_cross_norm_m")}


def mask_filter_params(masks: dict[str, Any], max_side_px: int) -> dict[str, Any]:
    """The ``masks`` section as A.1's mask filter (Path B's ``hands`` stage) runs the segmenter.

    - The built-in segmenter works at most ``max_side_px`` (``hands.mask_filter_max_side_px``)
      on its long side: the filter only asks which keypoints lie on the person. A smaller
      size already set, and a plug-in segmenter's settings, are kept.
    - Without the temporal close (``postprocess.temporal_close_frames``): that adds where the
      person was in the frames around, to keep such pixels out of the fill's sources, and a
      detection on them is not on the person in its own frame.
    - ``calibrate_recorded_hands`` None: Path B's hands are the landmarker's already.

    The ``hands_video`` rule takes this as its param, so a change to a key the filter does
    not read (the temporal close) does not rerun the hands stage and all of Path B after it.
    Its keys come sorted: Snakemake compares params as written, and an overlay that sets a
    masks key reorders the merged section. The caller's section is not changed; applying it
    twice gives the same section."""
    working = int(((masks.get("settings") or {}).get("builtin") or {}).get("max_side_px", max_side_px))
    coarse = with_builtin_segmenter(masks, max_side_px=min(working, int(max_side_px)))
    postprocess = {**(masks.get("postprocess") or {}), "temporal_close_frames": 0}
    # Path B's hands are the landmarker's already: the calibration is never read there
    coarse = {**coarse, "calibrate_recorded_hands": None}
    return _sorted_keys({**coarse, "postprocess": postprocess})


def _sorted_keys(value: Any) -> Any:
    """``value`` with every mapping in it rebuilt in sorted key order."""
    if isinstance(value, dict):
        return {k: _sorted_keys(value[k]) for k in sorted(value)}
    if isinstance(value, list):
        return [_sorted_keys(v) for v in value]
    return value
