"""The typed settings layer (ego2robot.settings) and the agreement of params.yaml, its schema
and the code (issue 39, item 2):

(a) every params.yaml key is in the schema, and every schema key is in params.yaml (or in
    OPTIONAL_SCHEMA_KEYS, with the reason it is not shipped);
(b) every params.yaml leaf is read: covered by a field of a registered settings dataclass,
    or, in a section still read as a mapping (DIRECT_READ_SECTIONS), named as a string in
    the code that reads it;
(c) every registered dataclass field is a params.yaml key, has no default that could
    disagree with the file, and the shipped section builds.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import re

import pytest
import yaml

from ego2robot import config, settings
from ego2robot.errors import ConfigError
from tests.helpers import REPO

PARAMS = config.load_params()
SCHEMA = yaml.safe_load(config.PARAMS_SCHEMA.read_text())

# Schema keys the shipped params.yaml does not set, and why (each one optional in the schema,
# and read by the code named).
OPTIONAL_SCHEMA_KEYS = {
    "sources.*.allow_empty": "an empty source's listing fails unless set (ego2robot/sources/__init__.py)",
    "sources.*.intrinsics.fx": "inside intrinsics, null as shipped (ego2robot/sources/video.py)",
    "sources.*.intrinsics.fy": "inside intrinsics, null as shipped",
    "sources.*.intrinsics.cx": "inside intrinsics, null as shipped",
    "sources.*.intrinsics.cy": "inside intrinsics, null as shipped",
    "sources.*.distortion.model": "inside distortion, null as shipped (ego2robot/sources/video.py)",
    "sources.*.distortion.coeffs": "inside distortion, null as shipped",
    "sources.*.distortion.balance": "inside distortion, null as shipped",
    "mix.robot_datasets[].frames": "a robot dataset's frame count where hours are not the weight (ego2robot/export/manifests.py)",
}

# Sections still read as mappings by their stage (not typed yet): each of their leaves must be
# named as a string in the code (ego2robot/, the Snakefile, workflow/) — weaker than a typed
# field (a name shared by two sections counts for both), but it catches a knob nothing reads.
DIRECT_READ_SECTIONS = {
    "workflow": "Snakefile / workflow/rules/common.smk",
    "sources": "ego2robot/sources/ (one adapter each)",
    "robots": "ego2robot/config.py",
    "hands.settings.wilor": "the WiLoR plug-in, ego2robot/models/wilor.py",
    "masks.settings.sam3": "the SAM 3 plug-in, ego2robot/models/sam3_video.py",
    "inpaint.settings.propainter": "the ProPainter plug-in, ego2robot/models/propainter.py",
    "depth.settings": "the depth plug-ins' free-form settings (DepthSettings.settings), ego2robot/models/depth_anything.py",
}


# --------------------------------------------------------------------------- walking both trees


def _resolve(node: dict) -> dict:
    """``node`` with its ``$ref`` followed and its ``allOf`` parts merged (properties united)."""
    while "$ref" in node:
        target = SCHEMA
        for part in node["$ref"].removeprefix("#/").split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    if "allOf" in node:
        merged = {k: v for k, v in node.items() if k != "allOf"}
        for part in node["allOf"]:
            part = _resolve(part)
            merged["properties"] = {**merged.get("properties", {}), **part.get("properties", {})}
            for key in ("additionalProperties", "patternProperties", "type"):
                if key in part and key not in merged:
                    merged[key] = part[key]
        node = merged
    return node


def _children(node: dict) -> tuple[dict, dict | None]:
    """(named properties, the schema of any other key or None) of an object schema."""
    node = _resolve(node)
    extra = node.get("additionalProperties")
    return node.get("properties", {}), (_resolve(extra) if isinstance(extra, dict) else None)


def schema_keys(node: dict, prefix: str = "") -> set[str]:
    """Every key the schema names, dotted; ``*`` for a map's free keys, ``[]`` for list items."""
    out: set[str] = set()
    props, extra = _children(node)
    for name, child in props.items():
        path = f"{prefix}.{name}" if prefix else name
        out.add(path)
        out |= schema_keys(child, path)
    if extra is not None and (extra.get("properties") or extra.get("additionalProperties")):
        out |= schema_keys(extra, f"{prefix}.*")
    items = _resolve(node).get("items")
    if isinstance(items, dict) and _resolve(items).get("properties"):
        out |= schema_keys(items, f"{prefix}[]")
    return out


def params_keys(value, node: dict, prefix: str = "", concrete: str = "") -> dict[str, str]:
    """Every key of ``value`` (params.yaml): its concrete dotted path → the same key in
    :func:`schema_keys`' notation (a map's free keys ``*``, list items ``[]``)."""
    out: dict[str, str] = {}
    props, extra = _children(node)
    if isinstance(value, dict):
        for name, child in value.items():
            path = f"{concrete}.{name}" if concrete else name
            if name in props:
                key, sub = (f"{prefix}.{name}" if prefix else name), props[name]
            elif extra is not None:
                key, sub = f"{prefix}.*", extra
            else:
                key, sub = (f"{prefix}.{name}" if prefix else name), {}
            out[path] = key
            out.update(params_keys(child, sub, key, path))
    elif isinstance(value, list):
        items = _resolve(node).get("items")
        if isinstance(items, dict) and _resolve(items).get("properties"):
            for k, item in enumerate(value):
                out.update(params_keys(item, items, f"{prefix}[]", f"{concrete}[{k}]"))
    return out


def params_leaves(value, path: str = "") -> set[str]:
    """Concrete dotted paths of every params.yaml value that is not a mapping (an empty
    mapping is a leaf too: a plug-in with no settings)."""
    if isinstance(value, dict) and value:
        return {
            leaf for name, child in value.items() for leaf in params_leaves(child, f"{path}.{name}" if path else name)
        }
    return {path}


def _under(path: str, sections) -> str | None:
    return next((s for s in sections if path == s or path.startswith(s + ".")), None)


# --------------------------------------------------------------------------- (a)


def test_every_params_key_is_in_the_schema_and_every_schema_key_in_params():
    named = schema_keys(SCHEMA)
    shipped = set(params_keys(PARAMS, SCHEMA).values())
    unnamed = {k for k in shipped - named if not k.endswith(".*")}
    assert not unnamed, f"params.yaml keys the schema does not name: {sorted(unnamed)}"
    missing = named - shipped - set(OPTIONAL_SCHEMA_KEYS)
    assert not missing, (
        f"schema keys params.yaml does not set (add them, or to OPTIONAL_SCHEMA_KEYS with why): {sorted(missing)}"
    )
    stale = set(OPTIONAL_SCHEMA_KEYS) - named
    assert not stale, f"OPTIONAL_SCHEMA_KEYS not in the schema: {sorted(stale)}"


# --------------------------------------------------------------------------- (b)


def _registered() -> dict[str, type]:
    """Import every module that registers a settings section (found in the source) and
    return the registry."""
    for path in sorted((REPO / "ego2robot").rglob("*.py")):
        if re.search(r"^@(?:settings\.)?section\(", path.read_text(), re.M):
            importlib.import_module(".".join(path.relative_to(REPO).with_suffix("").parts))
    return dict(settings.SECTIONS)


def _names_in_code() -> set[str]:
    """Every string constant of the package's code, the Snakefile and the workflow's rules
    and scripts (the keys a mapping is read by)."""
    names: set[str] = set()
    files = [*(REPO / "ego2robot").rglob("*.py"), *(REPO / "workflow").rglob("*.py")]
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                names.add(node.value)
    for path in [REPO / "Snakefile", *(REPO / "workflow" / "rules").glob("*.smk")]:
        names |= set(re.findall(r"""["']([A-Za-z_][A-Za-z0-9_]*)["']""", path.read_text()))
    return names


def _covered_by_fields(registry: dict[str, type]) -> set[str]:
    out: set[str] = set()
    for key, cls in registry.items():
        out |= set(settings.field_paths(cls, key))
    return out


def test_every_params_leaf_is_read_by_some_code():
    registry = _registered()
    typed = _covered_by_fields(registry)
    names = _names_in_code()
    notation = params_keys(PARAMS, SCHEMA)
    unread = []
    for leaf in sorted(params_leaves(PARAMS)):
        if leaf in typed:
            continue
        if _under(leaf, DIRECT_READ_SECTIONS):
            # the key's own name; under a map of free names (robots.sets.*) the map's
            name = next(p for p in reversed(notation.get(leaf, leaf).split(".")) if p != "*")
            if name not in names:
                unread.append(leaf)
            continue
        unread.append(leaf)
    assert not unread, f"params.yaml keys no code reads (no typed field, not named in a mapping read): {unread}"


def test_the_sections_without_a_typed_object_are_named():
    """A section neither typed nor read as a mapping is an oversight."""
    typed_roots = {key for key in _registered()}
    for section in PARAMS:
        inside = [k for k in typed_roots if k == section or k.startswith(section + ".")]
        assert inside or section in DIRECT_READ_SECTIONS, section


# --------------------------------------------------------------------------- (c)


def _shipped(key: str):
    node = PARAMS
    for part in key.split("."):
        node = node[part]
    return node


def test_every_field_is_a_params_key_without_a_second_default():
    registry = _registered()
    assert {
        "hands",
        "hands.settings.builtin",
        "hands.temporal",
        "vlm",
        "ik",
        "segment",
        "masks.settings.builtin",
        "masks.postprocess",
        "masks.person_envelope",
        "masks.calibrate_recorded_hands",
        "inpaint.settings.builtin",
        "depth",
        "composite",
        "render",
        "curation",
        "curation.l1",
        "curation.person_visible",
        "curation.l2",
        "curation.l3",
        "export",
        "mix",
    } <= set(registry)
    leaves = params_leaves(PARAMS)
    containers = {leaf.rsplit(".", k)[0] for leaf in leaves for k in range(1, leaf.count(".") + 1)}
    for key, cls in registry.items():
        for path in settings.field_paths(cls, key):
            assert path in leaves | containers, f"{cls.__name__}: {path} is not a params.yaml key"
        for field in dataclasses.fields(cls):
            has_default = field.default is not dataclasses.MISSING or field.default_factory is not dataclasses.MISSING
            assert not has_default, f"{cls.__name__}.{field.name} has a default in code (params.yaml holds every value)"


@pytest.mark.parametrize("key", sorted(_registered()))
def test_the_shipped_section_builds(key):
    cls = settings.SECTIONS[key]
    obj = cls.from_params(_shipped(key))
    for path, value in _leaf_values(obj, key).items():
        shipped = _shipped(path)
        if isinstance(value, list):  # typed list items (mix.ratios) against the file's mappings
            value = [dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for v in value]
        assert (list(value) if isinstance(value, tuple) else value) == shipped, path


def _leaf_values(obj, prefix: str) -> dict:
    out = {}
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        path = f"{prefix}.{field.name}"
        out.update(_leaf_values(value, path) if dataclasses.is_dataclass(value) else {path: value})
    return out


# --------------------------------------------------------------------------- the mechanism


@dataclasses.dataclass
class _Inner:
    count: int
    scale: float


@dataclasses.dataclass
class _Outer:
    name: str | None
    bounds: tuple[float, float]
    inner: _Inner
    free: dict


GOOD = {"name": None, "bounds": [0.1, 2], "inner": {"count": 3, "scale": 1}, "free": {"any": {"thing": 1}}}


def test_build_types_and_converts():
    obj = settings.build(_Outer, GOOD, "demo")
    assert obj == _Outer(None, (0.1, 2.0), _Inner(3, 1.0), {"any": {"thing": 1}})
    assert isinstance(obj.bounds, tuple) and isinstance(obj.inner.scale, float)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({**GOOD, "nmae": "x"}, r"^params\.yaml: demo\.nmae: unknown key \(misspelt\?\)$"),
        ({**GOOD, "inner": {"count": 3, "scale": 1, "extra": 0}}, r"^params\.yaml: demo\.inner\.extra: unknown key"),
        ({k: v for k, v in GOOD.items() if k != "bounds"}, r"^params\.yaml: demo\.bounds: missing"),
        ({**GOOD, "inner": {"count": 3}}, r"^params\.yaml: demo\.inner\.scale: missing"),
        ({**GOOD, "inner": {"count": 1.5, "scale": 1}}, r"^params\.yaml: demo\.inner\.count: "),
    ],
)
def test_build_errors_are_one_line_naming_the_key(values, message):
    with pytest.raises(ConfigError, match=message) as info:
        settings.build(_Outer, values, "demo")
    assert "\n" not in str(info.value)


def test_a_registered_section_rejects_an_unknown_key():
    from ego2robot.hands.temporal import TemporalSettings

    with pytest.raises(ConfigError, match=r"hands\.temporal\.sigma_px: unknown key"):
        TemporalSettings.from_params({**PARAMS["hands"]["temporal"], "sigma_px": 3.0})
