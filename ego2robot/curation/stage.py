"""The curation of one dataset (source × morphology): L1 per frame, L2 over the dataset, L3
from the per-episode audits, and the report.

Order (App. A.5): L1 flags and its stability erosion; L2 statistics over the frames still
valid, the range and sudden-change flags, the erosion applied once more (L2 can cut a
valid run short, and the export trains on contiguous runs); episodes whose invalid-frame
ratio exceeds ``max_invalid_ratio`` are discarded; then episodes the VLM audit judged
inconsistent. Frames of kept episodes that are still valid are the curated frames.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ego2robot.action.gaps import runs
from ego2robot.action.state_action import ARM_VALUES, StateAction, rotation_chart, state_action
from ego2robot.curation import l1, l2, l3
from ego2robot.curation.l1 import L1Settings
from ego2robot.curation.l2 import L2Settings
from ego2robot.curation.l3 import L3Settings
from ego2robot.curation.person_check import PersonVisibleSettings
from ego2robot.errors import InputError
from ego2robot.io import tables
from ego2robot.io.atomic import write_text_atomic
from ego2robot.io.curated import CURATED_FRAMES_SCHEMA, read_audit
from ego2robot.io.rendered import read_rendered
from ego2robot.settings import section

log = logging.getLogger(__name__)

L2_UNSTABLE = "unstable_after_l2"
INVALID_RATIO = "invalid_ratio"
NO_ROBOT = "no_robot"
FRAME_LEVEL = {**{r: "L1" for r in l1.L1_REASONS}, l2.OUT_OF_RANGE: "L2", l2.SUDDEN_CHANGE: "L2", L2_UNSTABLE: "L2"}


@section("curation")
@dataclass
class CurationSettings:
    """The ``curation`` section of ``params.yaml``, one typed object per sub-section (no
    defaults: :mod:`ego2robot.settings`); the curate job builds it once."""

    l1: L1Settings
    person_visible: PersonVisibleSettings  # the render stage's measure (its job gets only this)
    l2: L2Settings
    l3: L3Settings


def curation_settings(params: Mapping[str, Any] | CurationSettings) -> CurationSettings:
    """``params`` (the whole ``curation`` section) typed; a typed one as it is."""
    return params if isinstance(params, CurationSettings) else CurationSettings.from_params(params)


@dataclass
class EpisodeInput:
    """What curation reads of one rendered episode."""

    episode: str
    fps: float
    hands: list[str]
    facts: dict[str, np.ndarray]  # frames.parquet columns
    motion: StateAction  # full-rate state and action
    audit: dict[str, Any] = field(default_factory=lambda: {"status": l3.UNAUDITED, "why": "no audit"})


@dataclass
class EpisodeCuration:
    episode: str
    flags: l1.FrameFlags
    kept: bool
    reasons: list[str]  # episode-level reasons it was discarded
    invalid_ratio: float
    audit: dict[str, Any]


@dataclass
class DatasetCuration:
    episodes: list[EpisodeCuration]
    statistics: dict[str, Any]


def state_stream(motion: StateAction) -> np.ndarray:
    """(T, 14) state with each arm's rotation in a continuous chart (NaN where not valid)."""
    x = motion.state.copy()
    for arm in range(2):
        cols = slice(arm * ARM_VALUES, (arm + 1) * ARM_VALUES)
        valid = motion.arm_valid[:, arm]
        x[~valid, cols] = np.nan
        x[valid, cols.start + 3 : cols.start + 6] = rotation_chart(motion.R_cam_tcp[:, arm], valid)[valid]
    return x


def action_stream(motion: StateAction) -> np.ndarray:
    """(T, 14) action, NaN where the arm is not valid and on the last frame of each of its
    runs (whose action is the zero-motion convention, not a measured step)."""
    x = motion.action.copy()
    for arm in range(2):
        cols = slice(arm * ARM_VALUES, (arm + 1) * ARM_VALUES)
        x[~motion.arm_valid[:, arm], cols] = np.nan
        for _, end in runs(motion.arm_valid[:, arm]):
            x[end - 1, cols] = np.nan
    return x


def _masked(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    out = x.copy()
    out[~valid] = np.nan
    return out


def curate(inputs: list[EpisodeInput], params: CurationSettings | Mapping[str, Any]) -> DatasetCuration:
    """L1, L2 and L3 over one dataset; ``params`` is the ``curation`` section."""
    params = curation_settings(params)
    p1, p2, p3 = params.l1, params.l2, params.l3
    flags = [l1.l1_flags(e.facts, e.hands, e.fps, p1) for e in inputs]
    quantiles = p2.quantiles
    streams = {"state": [state_stream(e.motion) for e in inputs], "action": [action_stream(e.motion) for e in inputs]}
    streams = {k: [_masked(x, f.valid) for x, f in zip(v, flags)] for k, v in streams.items()}
    width = 2 * ARM_VALUES

    def pooled(name: str) -> np.ndarray:
        return np.concatenate(streams[name]) if inputs else np.zeros((0, width))

    lo, hi = l2.quantile_bounds(pooled("action"), quantiles, p2.iqr_factor)
    stats: dict[str, Any] = {"action_bounds": {"lo": lo.tolist(), "hi": hi.tolist()}, "sudden_change": {}}
    range_hits = [l2.out_of_range(x, lo, hi) for x in streams["action"]]
    change_hits = [np.zeros(len(f.valid), bool) for f in flags]
    sc = p2.sudden_change
    if sc.enabled:
        for name in sc.streams:
            spread = l2.spread(pooled(name), quantiles)
            for signal in sc.signals:
                signals = [l2.change_signal(x, signal, sc.residual_window_frames) for x in streams[name]]
                thresholds = l2.change_thresholds(signals, spread, sc.threshold_quantile, sc.threshold_factor)
                stats["sudden_change"][f"{name}.{signal}"] = thresholds.tolist()
                for k, s in enumerate(signals):
                    change_hits[k] |= l2.exceeds(s, thresholds)
    out = []
    for e, f, r, c in zip(inputs, flags, range_hits, change_hits):
        after_l1 = f.valid.copy()  # L2 judges (and records reasons on) the frames L1 left valid
        f.add(l2.OUT_OF_RANGE, r & after_l1)
        f.add(l2.SUDDEN_CHANGE, c & after_l1)
        f.add(L2_UNSTABLE, l1.erode_short_runs(f.valid, l1.min_run_frames(p1.erosion_min_run_s, e.fps)) & f.valid)
        n = len(f.valid)
        ratio = float((~f.valid).mean()) if n else 1.0
        reasons = []
        if not e.motion.arm_valid.any():
            reasons.append(NO_ROBOT)
        if ratio > p2.max_invalid_ratio:
            reasons.append(INVALID_RATIO)
        if l3.discards(e.audit, p3):
            reasons.append(l3.L3_INCONSISTENT)
        out.append(EpisodeCuration(e.episode, f, not reasons, reasons, ratio, e.audit))
    return DatasetCuration(out, stats)


def report(curation: DatasetCuration) -> dict[str, Any]:
    """Frames and episodes kept and removed at each level, by reason.

    A frame counts once per reason it has (``frames_by_reason``) and once at the first level
    that removed it (``frames_removed``); frames of discarded episodes are counted under the
    episode level that removed them.
    """
    total = sum(len(e.flags.valid) for e in curation.episodes)
    by_reason: Counter[str] = Counter()
    removed = Counter({"L1": 0, "L2": 0, "episode": 0})
    episode_reasons: Counter[str] = Counter()
    audits: Counter[str] = Counter()
    kept_frames = 0
    for e in curation.episodes:
        audits[e.audit.get("status", l3.UNAUDITED)] += 1
        for reason, mask in e.flags.reasons.items():
            by_reason[reason] += int(mask.sum())
        l1_bad = np.zeros(len(e.flags.valid), bool)
        for reason, mask in e.flags.reasons.items():
            if FRAME_LEVEL.get(reason) == "L1":
                l1_bad |= mask
        removed["L1"] += int(l1_bad.sum())
        removed["L2"] += int((~e.flags.valid & ~l1_bad).sum())
        for reason in e.reasons:
            episode_reasons[reason] += 1
        if e.kept:
            kept_frames += int(e.flags.valid.sum())
        else:
            removed["episode"] += int(e.flags.valid.sum())
    kept_episodes = sum(e.kept for e in curation.episodes)
    return {
        "episodes": {
            "total": len(curation.episodes),
            "kept": kept_episodes,
            "removed": len(curation.episodes) - kept_episodes,
            "removed_by_reason": dict(sorted(episode_reasons.items())),
            "l3_status": dict(sorted(audits.items())),
        },
        "frames": {
            "total": total,
            "kept": kept_frames,
            "removed_by_level": dict(removed),
            "by_reason": dict(sorted(by_reason.items())),
        },
        "per_episode": {
            e.episode: {
                "kept": e.kept,
                "reasons": e.reasons,
                "frames": len(e.flags.valid),
                "valid_frames": int(e.flags.valid.sum()),
                "invalid_ratio": round(e.invalid_ratio, 4),
                "l3": e.audit.get("status", l3.UNAUDITED),
            }
            for e in curation.episodes
        },
        "statistics": curation.statistics,
    }


def report_markdown(title: str, rep: dict[str, Any]) -> str:
    """The report as a short Markdown page."""
    ep, fr = rep["episodes"], rep["frames"]
    lines = [
        f"# Curation: {title}",
        "",
        f"Episodes: {ep['kept']} kept of {ep['total']}; frames: {fr['kept']} kept of {fr['total']}.",
        "",
        "| level | removed frames |",
        "|---|---|",
    ]
    lines += [f"| {level} | {count} |" for level, count in fr["removed_by_level"].items()]
    lines += ["", "| frame reason | frames |", "|---|---|"] + [f"| {r} | {c} |" for r, c in fr["by_reason"].items()]
    lines += ["", "| episode reason | episodes |", "|---|---|"]
    lines += [f"| {r} | {c} |" for r, c in ep["removed_by_reason"].items()] or ["| (none) | 0 |"]
    lines += ["", "L3 audit: " + ", ".join(f"{s} {c}" for s, c in ep["l3_status"].items()), ""]
    lines += ["| episode | kept | valid frames | invalid ratio | L3 | reasons |", "|---|---|---|---|---|---|"]
    for name, e in rep["per_episode"].items():
        lines.append(
            f"| {name} | {'yes' if e['kept'] else 'no'} | {e['valid_frames']}/{e['frames']} | "
            f"{e['invalid_ratio']:.2f} | {e['l3']} | {', '.join(e['reasons'])} |"
        )
    return "\n".join(lines) + "\n"


# --- I/O -----------------------------------------------------------------------------------


def read_episode_input(
    episode_dir: str | Path, robot_dir: str | Path, audit_file: str | Path | None, need: tuple[str, ...] = ()
) -> EpisodeInput:
    """One episode's curation input; ``need``: ``frames.parquet`` columns this curation reads
    that an older render stage did not write (:func:`needed_columns`)."""
    rendered = read_rendered(episode_dir, robot_dir)
    meta = rendered.meta
    motion = state_action(rendered.tcp_world, rendered.gripper_width, rendered.T_world_cam)
    path = Path(robot_dir) / "frames.parquet"
    facts = tables.read_render_frames(path)
    for name in need:
        if name not in facts:
            raise InputError(
                path,
                f"has no column {name!r} (written by an older render stage; rerun render, "
                f"or set curation.l1.{LATER_COLUMN_SWITCHES[name]}: false)",
            )
    if len(facts["frame"]) != meta.num_frames:
        raise InputError(path, f"has {len(facts['frame'])} rows, the episode {meta.num_frames}")
    return EpisodeInput(meta.episode, meta.fps, list(meta.hands), facts, motion, read_audit(audit_file))


# Each later ``frames.parquet`` column (``tables.RENDER_FRAMES_LATER``) and the
# ``curation.l1`` switch that makes L1 read it.
LATER_COLUMN_SWITCHES = {
    "person_fraction": "check_person_visible",
    "interpolated_left": "small_gaps_detected",
    "interpolated_right": "small_gaps_detected",
}


def needed_columns(params: L1Settings) -> tuple[str, ...]:
    """The later ``frames.parquet`` columns that the ``curation.l1`` settings make L1 read."""
    return tuple(name for name, switch in LATER_COLUMN_SWITCHES.items() if getattr(params, switch))


def curated_frames_table(curation: DatasetCuration) -> pa.Table:
    episodes, frames, valid, reasons = [], [], [], []
    for e in curation.episodes:
        n = len(e.flags.valid)
        episodes += [e.episode] * n
        frames.append(np.arange(n, dtype=np.int32))
        valid.append(e.flags.valid & e.kept)
        per_frame = e.flags.reason_lists()
        reasons += [r + e.reasons for r in per_frame]
    cat = lambda xs, dt: np.concatenate(xs) if xs else np.zeros(0, dt)  # noqa: E731
    return pa.table(
        {
            "episode": pa.array(episodes, pa.string()),
            "frame": pa.array(cat(frames, np.int32)),
            "valid": pa.array(cat(valid, bool)),
            "reasons": pa.array(reasons, pa.list_(pa.string())),
        },
        schema=CURATED_FRAMES_SCHEMA,
    )


def run_curation(
    items: list[tuple[str, str, str | None]],
    out_dir: str | Path,
    params: CurationSettings | Mapping[str, Any],
    title: str,
) -> dict[str, Any]:
    """Rule ``curate_dataset``: ``items`` are (episode dir, render dir, audit file) per episode;
    writes ``frames.parquet``, ``report.json`` and ``report.md`` into ``out_dir``; ``params``
    is the ``curation`` section (typed here, once per job)."""
    out_dir = Path(out_dir)
    params = curation_settings(params)
    inputs = [read_episode_input(*item, need=needed_columns(params.l1)) for item in items]
    curation = curate(inputs, params)
    rep = report(curation)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables.write_table(out_dir / "frames.parquet", curated_frames_table(curation))
    write_text_atomic(out_dir / "report.md", report_markdown(title, rep))
    write_text_atomic(out_dir / "report.json", json.dumps(rep, indent=1) + "\n")
    log.info(
        "curation %s: %d/%d episodes, %d/%d frames kept",
        title,
        rep["episodes"]["kept"],
        rep["episodes"]["total"],
        rep["frames"]["kept"],
        rep["frames"]["total"],
    )
    return rep
