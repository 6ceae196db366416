"""L3 episode audit by a VLM (App. A.5): does the composited robot video match its subtask?

The composited video is sampled at ``curation.l3.sample_fps`` (4 fps in the paper), the
frames downscaled to ``vlm.max_image_side_px``, and sent with App. A.5's prompt (its
``{description}`` filled with the episode's instruction) to the OpenAI-compatible endpoint
of ``vlm``. The reply's JSON ``{is_consistent, confidence, reasoning}`` is parsed leniently
(code fences, prose around it, trailing commas, ``"true"``/``"yes"`` strings, confidence as
a string or a percentage); an unusable reply is asked again by the client's retry loop.

Statuses: ``consistent`` / ``inconsistent`` (audited), ``unaudited`` (L3 disabled or no
endpoint configured: kept, and marked so in the report and the export metadata — never
silently passed). An endpoint that stays down or keeps answering garbage after the
client's retries fails the job with one line, so a rerun audits it once the endpoint is back.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.io.curated import UNAUDITED
from ego2robot.settings import section
from ego2robot.vlm.client import AnswerRejected, downscale, fill_prompt, json_values

log = logging.getLogger(__name__)

CONSISTENT = "consistent"
INCONSISTENT = "inconsistent"
L3_INCONSISTENT = "l3_inconsistent"


@section("curation.l3")
@dataclass
class L3Settings:
    """The ``curation.l3`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    enabled: bool
    sample_fps: float  # frames sent per second of video
    discard_min_confidence: float  # an inconsistent episode is discarded at this confidence or above
    prompt: str  # {description} filled by plain substitution


def l3_settings(l3: Mapping[str, Any] | L3Settings) -> L3Settings:
    """``l3`` (the ``curation.l3`` section) typed; a typed one as it is."""
    return l3 if isinstance(l3, L3Settings) else L3Settings.from_params(l3)


_TRUE = {"true", "yes", "1", "consistent"}
_FALSE = {"false", "no", "0", "inconsistent"}


def sample_indices(num_frames: int, fps: float, sample_fps: float) -> np.ndarray:
    """Frame indices at times k / sample_fps (k = 0, 1, …) inside the video."""
    if num_frames <= 0:
        return np.zeros(0, int)
    duration = num_frames / fps
    times = np.arange(0.0, duration, 1.0 / sample_fps)
    return np.unique(np.minimum(np.round(times * fps).astype(int), num_frames - 1))


def _as_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise AnswerRejected(f"is_consistent is {value!r}, not a boolean")


def _as_confidence(value: Any) -> float:
    try:
        text = str(value).strip().rstrip("%")
        conf = float(text)
    except ValueError:
        raise AnswerRejected(f"confidence is {value!r}, not a number") from None
    if str(value).strip().endswith("%") or conf > 1.0:
        conf /= 100.0
    if not 0.0 <= conf <= 1.0:
        raise AnswerRejected(f"confidence {value!r} is outside [0, 1]")
    return conf


def parse_audit(text: str) -> dict[str, Any]:
    """``{"is_consistent": bool, "confidence": float, "reasoning": str}`` from a model reply."""
    for value in json_values(text, "{"):
        if isinstance(value, dict) and "is_consistent" in value:
            return {
                "is_consistent": _as_bool(value["is_consistent"]),
                "confidence": _as_confidence(value.get("confidence", 1.0)),
                "reasoning": str(value.get("reasoning", ""))[:2000],
            }
    raise AnswerRejected(f"no JSON object with is_consistent in the answer ({text[:80]!r}...)")


def audit_prompt(template: str, description: str) -> str:
    """App. A.5's L3 prompt with the subtask description filled in."""
    return fill_prompt(template, description=description)


def audit_video(
    video_path: str | Path,
    description: str,
    fps: float,
    num_frames: int,
    l3: L3Settings | Mapping[str, Any],
    vlm: dict[str, Any],
    client: Any = None,
) -> dict[str, Any]:
    """The audit record of one composited episode video (see the module doc for statuses)."""
    l3 = l3_settings(l3)
    record: dict[str, Any] = {"description": description, "sample_fps": l3.sample_fps}
    if not l3.enabled or not vlm.get("endpoint"):
        why = "curation.l3.enabled is false" if not l3.enabled else "no vlm.endpoint configured"
        return {**record, "status": UNAUDITED, "why": why}
    from ego2robot.io import video
    from ego2robot.vlm.client import ChatClient, ChatSettings

    indices = sample_indices(num_frames, fps, l3.sample_fps)
    images = [downscale(f, int(vlm["max_image_side_px"])) for f in video.iter_frames_at(video_path, indices)]
    client = client or ChatClient(ChatSettings.from_chat_params(vlm))
    answer = client.ask(audit_prompt(l3.prompt, description), images, parse_audit)
    status = CONSISTENT if answer["is_consistent"] else INCONSISTENT
    log.info("L3 %s: %s (confidence %.2f) over %d frames", video_path, status, answer["confidence"], len(images))
    return {**record, "status": status, "frames_sent": len(images), "model": vlm["model"], **answer}


def discards(record: dict[str, Any], l3: L3Settings | Mapping[str, Any]) -> bool:
    """Whether an audit record removes its episode: inconsistent with enough confidence
    (a record without a confidence counts as certain)."""
    return (
        record.get("status") == INCONSISTENT
        and float(record.get("confidence", 1.0)) >= l3_settings(l3).discard_min_confidence
    )
