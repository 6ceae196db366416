"""A minimal client for any OpenAI-compatible chat endpoint (vLLM, llama.cpp, hosted Qwen).

``POST {endpoint}/chat/completions`` with one user message holding the text prompt and the
images as base64 JPEG data URLs — the request shape every such server accepts. The API key
is read from the environment variable ``vlm.api_key_env`` names and sent as a bearer token;
it is never logged or written anywhere.

Failures are retried ``max_retries`` times with exponential backoff (``backoff_s``, doubled
each time): transport errors, timeouts, HTTP 429 and 5xx, and answers the caller's parser
rejects. Other HTTP errors (a wrong URL, a bad key) fail at once. The last failure raises
:class:`~ego2robot.errors.VLMError`.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import cv2
import numpy as np
import requests

from ego2robot.errors import ConfigError, VLMError
from ego2robot.settings import build, section

log = logging.getLogger(__name__)
T = TypeVar("T")


class AnswerRejected(ValueError):
    """Raised by a parser when the model's answer is not usable (the request is retried)."""


@dataclass
class ChatSettings:
    """What a :class:`ChatClient` reads of the ``vlm`` section (all of it but the A.2
    segmentation's ``sample_fps``: the L3 audit gets the section without it, so that editing
    it does not rerun the audits). ``endpoint`` None = no VLM (a :class:`ChatClient` on it is
    a ConfigError)."""

    endpoint: str | None
    model: str
    api_key_env: str
    timeout_s: float
    max_retries: int
    backoff_s: float
    max_image_side_px: int
    temperature: float
    max_tokens: int
    frames_as: str  # images: one image_url part per frame; video: one video_url part

    @classmethod
    def from_chat_params(cls, values: dict[str, Any]) -> ChatSettings:
        """The client's keys of a ``vlm`` section (``sample_fps`` there or not)."""
        return build(cls, {k: v for k, v in values.items() if k != "sample_fps"}, "vlm")


@section("vlm")
@dataclass
class VLMSettings(ChatSettings):
    """The ``vlm`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    sample_fps: float  # A.2 segmentation's frames per second (curation.l3 has its own)


_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.S | re.I)
_TRAILING_COMMA = re.compile(r",\s*([\]}])")


def json_values(text: str, opening: str) -> Iterator[Any]:
    """JSON values a model reply holds between ``opening`` (``[`` or ``{``) and its closing
    bracket: inside code fences first, then the whole reply; trailing commas forgiven."""
    closing = {"[": "]", "{": "}"}[opening]
    for candidate in [m.group(1) for m in _FENCE.finditer(text)] + [text]:
        start, end = candidate.find(opening), candidate.rfind(closing)
        if start < 0 or end <= start:
            continue
        chunk = candidate[start : end + 1]
        for attempt in (chunk, _TRAILING_COMMA.sub(r"\1", chunk)):
            try:
                yield json.loads(attempt)
            except json.JSONDecodeError:
                continue


def downscale(rgb: np.ndarray, max_side_px: int) -> np.ndarray:
    """``rgb`` resized (area filter) so its longer side is at most ``max_side_px``."""
    h, w = rgb.shape[:2]
    scale = max_side_px / max(h, w)
    if scale >= 1.0:
        return rgb
    return cv2.resize(rgb, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)


def jpeg_base64(rgb: np.ndarray, quality: int = 85) -> str:
    """One RGB frame as base64 JPEG."""
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("could not encode a frame as JPEG")
    return base64.b64encode(jpeg.tobytes()).decode()


def image_part(rgb: np.ndarray, quality: int = 85) -> dict[str, Any]:
    """One RGB frame as an ``image_url`` content part (base64 JPEG data URL)."""
    return {"type": "image_url", "image_url": {"url": "data:image/jpeg;base64," + jpeg_base64(rgb, quality)}}


def video_part(frames: Sequence[np.ndarray], quality: int = 85) -> dict[str, Any]:
    """Frames as one ``video_url`` content part: a ``data:video/jpeg;base64,`` URL of the
    frames' base64 JPEGs joined by commas, the form vLLM's OpenAI-compatible server reads
    as a video of those frames (Qwen VL then sees them with its temporal encoding)."""
    return {
        "type": "video_url",
        "video_url": {"url": "data:video/jpeg;base64," + ",".join(jpeg_base64(f, quality) for f in frames)},
    }


def fill_prompt(template: str, **values: Any) -> str:
    """Plain ``{name}`` substitution (``str.format`` would choke on the JSON braces)."""
    for name, value in values.items():
        template = template.replace("{" + name + "}", str(value))
    return template


class ChatClient:
    """Chat completions against ``settings.endpoint`` with retries (see the module docstring)."""

    def __init__(
        self,
        settings: ChatSettings,
        session: requests.Session | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not settings.endpoint:
            raise ConfigError("vlm.endpoint", "no VLM endpoint configured (an OpenAI-compatible base URL)")
        self.settings = settings
        self.endpoint = str(settings.endpoint).rstrip("/")
        self.session = session or requests.Session()
        self.sleep = sleep

    def _headers(self) -> dict[str, str]:
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(self.settings.api_key_env, "")
        if key:
            headers["Authorization"] = f"Bearer {key}"
        return headers

    def _request(self, prompt: str, images: Sequence[np.ndarray]) -> str:
        content: list[dict[str, Any]] = [{"type": "text", "text": prompt}]
        if self.settings.frames_as == "video" and len(images) > 1:
            content.append(video_part(images))
        else:
            content.extend(image_part(im) for im in images)
        body = {
            "model": self.settings.model,
            "messages": [{"role": "user", "content": content}],
            "temperature": self.settings.temperature,
            "max_tokens": self.settings.max_tokens,
        }
        response = self.session.post(
            f"{self.endpoint}/chat/completions", json=body, headers=self._headers(), timeout=self.settings.timeout_s
        )
        if response.status_code == 429 or response.status_code >= 500:
            raise _Retryable(f"HTTP {response.status_code}")
        if response.status_code >= 400:
            raise VLMError(self.endpoint, f"HTTP {response.status_code}: {response.text[:200]!r}")
        try:
            return str(response.json()["choices"][0]["message"]["content"])
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            raise _Retryable(f"not a chat completion ({type(exc).__name__})") from None

    def ask(self, prompt: str, images: Sequence[np.ndarray] = (), parse: Callable[[str], T] = str) -> T:
        """The parsed answer to ``prompt`` with ``images``; retried as the module says."""
        delay, last = self.settings.backoff_s, "no attempt"
        for attempt in range(self.settings.max_retries + 1):
            if attempt:
                log.warning("VLM attempt %d failed (%s); retrying in %.1f s", attempt, last, delay)
                self.sleep(delay)
                delay *= 2
            try:
                return parse(self._request(prompt, images))
            except requests.Timeout:
                last = f"timed out after {self.settings.timeout_s} s"
            except requests.ConnectionError as exc:
                last = f"connection failed ({type(exc).__name__})"
            except _Retryable as exc:
                last = str(exc)
            except AnswerRejected as exc:
                last = f"unusable answer: {exc}"
        raise VLMError(self.endpoint, f"{last} (after {self.settings.max_retries + 1} attempts)")


class _Retryable(Exception):
    pass
