"""Typed settings: a section of ``params.yaml`` as one dataclass object, built by OmegaConf.

A stage declares the shape of its section as a dataclass and registers it under the
section's dotted key::

    @settings.section("hands.temporal")
    @dataclass
    class TemporalSettings:
        lambda_smooth: float
        ...

and builds the object once per job from the validated config:
``TemporalSettings.from_params(params["hands"]["temporal"])`` (the same as
``settings.build(TemporalSettings, params["hands"]["temporal"])``). OmegaConf's structured
configs do the work (``OmegaConf.structured`` → ``OmegaConf.merge`` with the section →
``OmegaConf.to_object``): types are checked and converted (an int where a float is declared
becomes a float; a field annotated ``tuple[...]`` comes back a tuple), nested dataclasses
are built from nested mappings, ``dict[str, Any]`` fields are left free-form (plug-in
settings).

**No defaults in code.** The fields carry no default values: every value comes from the
file, so a second default that could disagree with ``params.yaml`` cannot exist (issue 39:
``MediaPipeSettings`` had 0.5 where the file says 0.4). A key the section lacks is a
:class:`~ego2robot.errors.ConfigError` naming it (``params.yaml: hands.temporal.lambda_bio:
missing ...``), and so is a key the dataclass does not know (``unknown key (misspelt?)``)
or a value of the wrong type. Constants that are not knobs (the temporal optimiser's
noise scales, the IK step) are module constants beside the code that uses them, not
fields. Tests that want a variant take the shipped section and override a few keys
(``tests.shipped_settings``); ``tests/test_settings.py`` checks that every field is
a ``params.yaml`` key and every ``params.yaml`` key is read.

:data:`SECTIONS` maps each registered dotted key to its dataclass (the test walks it).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException

from ego2robot.errors import ConfigError

T = TypeVar("T")

SECTIONS: dict[str, type] = {}  # dotted params.yaml key → the dataclass of that section


def section(key: str) -> Callable[[type[T]], type[T]]:
    """Class decorator (above ``@dataclass``): register the dataclass as the shape of the
    ``params.yaml`` section ``key`` and give it ``from_params(values)`` = :func:`build`."""

    def register(cls: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__}: settings.section goes above @dataclass")
        if SECTIONS.get(key, cls) is not cls:
            raise TypeError(f"params section {key!r} registered twice ({SECTIONS[key].__name__}, {cls.__name__})")
        SECTIONS[key] = cls
        cls.params_key = key  # type: ignore[attr-defined]
        cls.from_params = classmethod(lambda c, values: build(c, values, key))  # type: ignore[attr-defined]
        return cls

    return register


def build(cls: type[T], values: Mapping[str, Any] | None, key: str | None = None) -> T:
    """``values`` (the section ``key`` of the validated config) as a ``cls`` object; a
    missing, unknown or mistyped key raises a one-line :class:`ConfigError` naming it."""
    key = key or getattr(cls, "params_key", cls.__name__)
    if values is not None and not isinstance(values, Mapping):
        raise ConfigError(key, f"expected a mapping, got {type(values).__name__}")
    try:
        merged = OmegaConf.merge(OmegaConf.structured(cls), dict(values or {}))
        missing = sorted(OmegaConf.missing_keys(merged))
        if missing:
            raise ConfigError(f"{key}.{missing[0]}", "missing (params.yaml sets every knob; the code has no default)")
        obj = OmegaConf.to_object(merged)
    except ConfigKeyError as exc:
        raise ConfigError(f"{key}.{exc.full_key}", "unknown key (misspelt?)") from None
    except MissingMandatoryValue as exc:
        raise ConfigError(
            f"{key}.{exc.full_key}", "missing (params.yaml sets every knob; the code has no default)"
        ) from None
    except OmegaConfBaseException as exc:
        problem = str(exc.msg).splitlines()[0] if exc.msg else type(exc).__name__
        raise ConfigError(f"{key}.{exc.full_key}" if exc.full_key else key, problem) from None
    return _with_tuples(obj)


def _with_tuples(obj: Any) -> Any:
    """``obj`` with every field annotated ``tuple[...]`` a tuple (OmegaConf gives lists),
    nested dataclasses included."""
    hints = typing.get_type_hints(type(obj))
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if dataclasses.is_dataclass(value):
            _with_tuples(value)
        elif typing.get_origin(hints[field.name]) is tuple and isinstance(value, list):
            setattr(obj, field.name, tuple(value))
    return obj


def field_paths(cls: type, prefix: str) -> dict[str, type]:
    """Every leaf field of the dataclass ``cls`` as a dotted key under ``prefix`` → its type
    (nested dataclasses walked; a ``dict`` field is one leaf: free-form plug-in settings)."""
    out: dict[str, type] = {}
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        path = f"{prefix}.{field.name}"
        kind = hints[field.name]
        if dataclasses.is_dataclass(kind):
            out.update(field_paths(kind, path))
        else:
            out[path] = kind
    return out
