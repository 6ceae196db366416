"""Training-mix manifests: per-source sampling weights for each Ego2R : robot ratio (paper §4 mixing).

For a ratio e : r, the Ego2R group (every exported source × morphology dataset) gets the
share e / (e + r) of the samples and the robot group (``mix.robot_datasets``) r / (e + r).
Inside a group, a dataset's weight is proportional to its hours (default), its frames, or
uniform (``mix.within_group_weighting``):

    w_i = share_group · h_i / Σ_{j ∈ group} h_j

so the weights sum to 1 and the Ego2R weights sum to e / (e + r) exactly. A group that holds
nothing (no frame exported, no robot dataset declared) cannot take its share: the other
group takes all of it, and the manifest says so (``ratio_met: false`` and a warning) instead
of failing the run. Every
configuration draws the same total number of frames (``mix.total_frames``); a dataset's
expected draws are w_i · total_frames, and where its size is known the manifest also gives
how many passes over it that is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ego2robot import settings
from ego2robot.errors import ConfigError


@dataclass
class RatioSettings:
    """One ``mix.ratios`` entry: Ego2R : robot = ``ego2robot`` : ``robot``."""

    name: str
    ego2robot: float
    robot: float


@settings.section("mix")
@dataclass
class MixSettings:
    """The ``mix`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`).

    ``robot_datasets`` entries stay mappings read by name: their ``frames`` key is optional
    (absent in the shipped file; a dataset's size where hours are not the weight), and a
    dataclass field cannot be optional without a default in code (docs/decisions.md). The
    schema checks their keys (name, location, hours required; frames optional)."""

    ratios: list[RatioSettings]
    robot_datasets: list[dict[str, Any]]  # {name, location, hours[, frames]}
    total_frames: int  # frames every configuration draws
    within_group_weighting: str  # hours | frames | uniform


def mix_settings(mix: Mapping[str, Any] | MixSettings) -> MixSettings:
    """``mix`` (the whole section) typed; a typed one as it is."""
    return mix if isinstance(mix, MixSettings) else MixSettings.from_params(mix)


def ratio_settings(ratio: Mapping[str, Any] | RatioSettings) -> RatioSettings:
    """One ``mix.ratios`` entry typed; a typed one as it is."""
    return ratio if isinstance(ratio, RatioSettings) else settings.build(RatioSettings, ratio, "mix.ratios[]")


def dataset_entry(info: dict[str, Any], location: str) -> dict[str, Any]:
    """A manifest row of one exported LeRobot dataset, from its ``meta/info.json``."""
    extra = info.get("ego2robot", {})
    frames = int(info["total_frames"])
    fps = float(info["fps"])
    return {
        "name": f"{extra.get('source')}/{extra.get('morphology')}",
        "group": "ego2robot",
        "location": location,
        "embodiment": extra.get("embodiment"),
        "frames": frames,
        "fps": fps,
        "hours": frames / fps / 3600.0 if fps > 0 else 0.0,
        "episodes": int(info["total_episodes"]),
    }


def _sizes(rows: list[dict[str, Any]], rule: str) -> list[float]:
    """Each dataset's size under ``mix.within_group_weighting``."""
    if rule == "uniform":
        return [1.0] * len(rows)
    if rule not in ("hours", "frames"):
        raise ConfigError("mix.within_group_weighting", f"{rule!r} is not hours, frames or uniform")
    missing = [r["name"] for r in rows if r.get(rule) is None]
    if missing:
        raise ConfigError(
            "mix.within_group_weighting", f"{rule!r} needs {rule} for every dataset; missing for {missing}"
        )
    return [float(r[rule]) for r in rows]


def _within(sizes: list[float]) -> list[float]:
    total = sum(sizes)
    return [s / total if total > 0 else 0.0 for s in sizes]


def manifest(
    ratio: RatioSettings | Mapping[str, Any],
    ego_rows: list[dict[str, Any]],
    mix: MixSettings | Mapping[str, Any],
) -> dict[str, Any]:
    """The manifest of one ``mix.ratios`` entry over the exported Ego2R datasets."""
    ratio, mix = ratio_settings(ratio), mix_settings(mix)
    robot_rows = [
        {
            "name": d["name"],
            "group": "robot",
            "location": d["location"],
            "hours": float(d["hours"]),
            "frames": d.get("frames"),
            "embodiment": f"robot_{d['name']}",
        }
        for d in mix.robot_datasets
    ]
    e, r = ratio.ego2robot, ratio.robot
    if e + r <= 0:
        raise ConfigError(f"mix.ratios.{ratio.name}", "ego2robot + robot must be positive")
    shares = {"ego2robot": e / (e + r), "robot": r / (e + r)}
    rule = mix.within_group_weighting
    groups = {"ego2robot": ego_rows, "robot": robot_rows}
    # A group with nothing in it (no frame exported, no robot data declared) cannot take its
    # share: the other group takes all of it and the manifest says so, rather than failing
    # the run of a source that yielded no data.
    sizes = {g: _sizes(rows, rule) for g, rows in groups.items()}
    empty = [g for g in groups if shares[g] > 0 and sum(sizes[g]) <= 0]
    warnings = []
    if len(empty) == 2 or (empty and shares[next(g for g in groups if g not in empty)] <= 0):
        raise ConfigError(
            f"mix.ratios.{ratio.name}",
            f"no data to draw from: the {', '.join(empty)} group(s) "
            "hold nothing (nothing exported, or no mix.robot_datasets)",
        )
    if empty:
        (gone,) = empty
        other = "robot" if gone == "ego2robot" else "ego2robot"
        warnings.append(
            f"the {gone} group holds nothing ({len(groups[gone])} dataset(s), zero {rule}); "
            f"its share {shares[gone]:.3f} goes to the {other} group, so the ratio is not met"
        )
        shares = {gone: 0.0, other: 1.0}
    total = mix.total_frames
    out_rows = []
    for group, rows in groups.items():
        for row, w in zip(rows, _within(sizes[group])):
            weight = shares[group] * w
            entry = {**row, "weight": weight, "expected_frames": weight * total}
            if row.get("frames"):
                entry["passes"] = weight * total / float(row["frames"])
            out_rows.append(entry)
    return {
        "name": ratio.name,
        "ratio": {"ego2robot": e, "robot": r},
        "shares": shares,
        "within_group_weighting": rule,
        "total_frames": total,
        "datasets": out_rows,
        "weight_sum": sum(x["weight"] for x in out_rows),
        "ratio_met": not warnings,
        "warnings": warnings,
    }


def summary_markdown(m: dict[str, Any]) -> str:
    """A readable page of one manifest."""
    lines = [
        f"# Mix {m['name']}: Ego2R : robot = {m['ratio']['ego2robot']:g} : {m['ratio']['robot']:g}",
        "",
        f"Ego2R share {m['shares']['ego2robot']:.4f}, robot share {m['shares']['robot']:.4f}; weights within a "
        f"group by {m['within_group_weighting']}; {m['total_frames']:,} frames per configuration.",
        "",
        *(f"**Warning:** {w}." for w in m.get("warnings", [])),
        "| dataset | group | hours | weight | expected frames |",
        "|---|---|---|---|---|",
    ]
    for d in m["datasets"]:
        lines.append(
            f"| {d['name']} | {d['group']} | {d['hours']:.4g} | {d['weight']:.6f} | {d['expected_frames']:,.0f} |"
        )
    return "\n".join(lines) + "\n"
