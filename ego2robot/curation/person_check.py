"""What removal missed: the share of a composite frame where a person is still visible and
no robot is drawn (the L1 check ``person_visible``; not from the paper, issue 20).

The render stage measures it on every composite frame (Eq. 9) with the learned person
prior (:class:`ego2robot.visual.person_prior.PersonPrior`) and records it in
``frames.parquet`` as ``person_fraction``; L1 compares it with
``curation.l1.max_person_fraction``. The robot's shown pixels are left out, grown by
``robot_margin_fraction`` of the image's shorter side: the prior works at 256 × 256 and its
edges are blurry, so it spills a few pixels past anything it fires on (the robot included).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ego2robot.settings import section
from ego2robot.visual.person_prior import PersonPrior, person_pixels, synthetic_pixels


@section("curation.person_visible")
@dataclass
class PersonVisibleSettings:
    """The ``curation.person_visible`` section of ``params.yaml`` (no defaults:
    :mod:`ego2robot.settings`)."""

    model: str  # PersonPrior model: general | landscape
    probability_threshold: float  # P(person) above it is the person
    robot_margin_fraction: float  # robot-mask growth, share of the shorter side
    skip_sources: list[str]  # sources not measured


def person_visible_settings(params: Mapping[str, Any] | PersonVisibleSettings) -> PersonVisibleSettings:
    """``params`` (the ``curation.person_visible`` section) typed; a typed one as it is."""
    return params if isinstance(params, PersonVisibleSettings) else PersonVisibleSettings.from_params(params)


def margin_px(shape: tuple[int, int], margin_fraction: float) -> int:
    """The robot-mask growth in pixels for an image of ``shape`` (H, W)."""
    return int(round(margin_fraction * min(shape[:2])))


def grow(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` dilated by a disc of ``radius`` pixels (unchanged for radius 0)."""
    if radius <= 0 or not mask.any():
        return np.asarray(mask, bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.dilate(mask.astype(np.uint8), kernel) > 0


def person_fraction(probability: np.ndarray, robot_shown: np.ndarray | None, threshold: float, radius: int) -> float:
    """Share of the image that the prior calls the person, outside the grown robot mask."""
    person = person_pixels(probability, threshold)
    if robot_shown is not None:
        person &= ~grow(robot_shown, radius)
    return float(person.mean())


def skipped(params: PersonVisibleSettings | Mapping[str, Any], source: str, provenance: dict[str, Any]) -> bool:
    """Whether the check leaves this episode unmeasured: a source of ``skip_sources``, or
    synthetic-renderer pixels (docs/curation.md: the prior calls most of them a person)."""
    return source in person_visible_settings(params).skip_sources or synthetic_pixels(provenance)


class PersonCheck:
    """Per composite frame, :func:`person_fraction`; ``params`` is ``curation.person_visible``.
    With ``skip`` (:func:`skipped`) no prior is loaded and every frame reads NaN (not measured)."""

    def __init__(self, params: PersonVisibleSettings | Mapping[str, Any], skip: bool = False) -> None:
        params = person_visible_settings(params)
        self.threshold = params.probability_threshold
        self.margin_fraction = params.robot_margin_fraction
        self.prior = None if skip else PersonPrior(params.model)

    def __call__(self, composite: np.ndarray, robot_shown: np.ndarray | None) -> float:
        if self.prior is None:
            return float("nan")
        radius = margin_px(composite.shape, self.margin_fraction)
        return person_fraction(self.prior(composite), robot_shown, self.threshold, radius)

    def close(self) -> None:
        if self.prior is not None:
            self.prior.close()

    def __enter__(self) -> PersonCheck:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
