"""App. A.2 subtask segmentation answers: parse the VLM's JSON array robustly, clean the
times, and merge the 60-second clips back into one timeline.

Models wrap JSON in prose or code fences, leave trailing commas, write times as strings,
step outside the clip or overlap neighbours. :func:`subtasks_from_answer` takes all of
that; an answer with no usable subtask raises
:class:`~ego2robot.vlm.client.AnswerRejected`, so the client asks again.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

from ego2robot.vlm.client import AnswerRejected, json_values

_TRAILING_COMMA = re.compile(r",\s*([\]}])")


@dataclass(frozen=True)
class Subtask:
    description: str
    start_s: float
    end_s: float


def presplit(duration_s: float, clip_s: float = 60.0) -> list[tuple[float, float]]:
    """[start, end) clips of at most ``clip_s`` seconds covering the video (A.2 pre-split)."""
    if duration_s <= 0:
        return []
    count = max(1, math.ceil(duration_s / clip_s - 1e-9))
    return [(k * clip_s, min((k + 1) * clip_s, duration_s)) for k in range(count)]


def extract_json_array(text: str) -> list[Any]:
    """The first JSON array in ``text`` (inside code fences or prose; trailing commas ok)."""
    for value in json_values(text, "["):
        if isinstance(value, list):
            return value
    # An object that wraps the list, e.g. {"subtasks": [...]}.
    try:
        value = json.loads(_TRAILING_COMMA.sub(r"\1", text.strip()))
        if isinstance(value, dict):
            for item in value.values():
                if isinstance(item, list):
                    return item
    except json.JSONDecodeError:
        pass
    raise AnswerRejected(f"no JSON array in the answer ({text[:80]!r}...)")


def parse_time(value: Any) -> float:
    """Seconds from 12, 12.5, "12.5", "12.5s", "0:12", "1:02.5" (NaN when unreadable)."""
    if isinstance(value, bool):
        return math.nan
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        return math.nan
    text = value.strip().lower().removesuffix("seconds").removesuffix("sec").removesuffix("s").strip()
    try:
        if ":" in text:
            seconds = 0.0
            for part in text.split(":"):
                seconds = 60.0 * seconds + float(part)
            return seconds
        return float(text)
    except ValueError:
        return math.nan


def _clean(subtasks: list[Subtask], min_subtask_s: float) -> list[Subtask]:
    """Sorted, overlaps cut at the previous end, too-short ones dropped."""
    out: list[Subtask] = []
    for task in sorted(subtasks, key=lambda s: (s.start_s, s.end_s)):
        start = max(task.start_s, out[-1].end_s) if out else task.start_s
        if task.end_s - start >= min_subtask_s:
            out.append(Subtask(task.description, start, task.end_s))
    return out


def subtasks_from_answer(text: str, duration_s: float, min_subtask_s: float = 1.0) -> list[Subtask]:
    """The subtasks of one clip's answer, times clamped to [0, ``duration_s``]."""
    found = []
    for item in extract_json_array(text):
        if not isinstance(item, dict):
            continue
        description = str(item.get("description") or item.get("instruction") or "").strip()
        start = parse_time(item.get("start_time", item.get("start")))
        end = parse_time(item.get("end_time", item.get("end")))
        if not description or not (math.isfinite(start) and math.isfinite(end)):
            continue
        start, end = max(0.0, min(start, duration_s)), max(0.0, min(end, duration_s))
        if end > start:
            found.append(Subtask(description, start, end))
    subtasks = _clean(found, min_subtask_s)
    if not subtasks:
        raise AnswerRejected(f"no usable subtask in {len(found)} parsed item(s)")
    return subtasks


def merge_clips(
    clips: list[tuple[float, list[Subtask]]], min_subtask_s: float = 1.0, join_gap_s: float = 0.5
) -> list[Subtask]:
    """One timeline from per-clip subtasks (clip start, clip-relative subtasks).

    A subtask cut by a clip boundary comes back as two with the same description, one
    ending at the boundary and one starting there: those are joined.
    """
    absolute = [Subtask(t.description, start + t.start_s, start + t.end_s) for start, tasks in clips for t in tasks]
    merged: list[Subtask] = []
    for task in _clean(absolute, 0.0):
        if (
            merged
            and task.description.lower() == merged[-1].description.lower()
            and task.start_s - merged[-1].end_s <= join_gap_s
        ):
            merged[-1] = Subtask(merged[-1].description, merged[-1].start_s, task.end_s)
        else:
            merged.append(task)
    return [t for t in merged if t.end_s - t.start_s >= min_subtask_s]
