"""L1 frame validity (App. A.5) from the render stage's per-frame facts (``frames.parquet``).

A frame is valid when every hand the episode follows was detected (with
``small_gaps_detected``, also a frame inside a gap that A.1 interpolates, ≤
``action.max_interp_frames``: the hand has a pose there, and runs found a few frames apart
are then one run, not fragments for the erosion to remove), every tracked arm's IK
position error is below ``max_tracking_error_m``, the composited robot shows at least
``min_robot_visible_px`` pixels, and no self-collision occurs. It is also invalid when the
bimanual cross-arm contacts exceed ``max_cross_arm_contacts`` or the robot mask covers more
than ``max_robot_mask_fraction`` of the image, and (not from the paper: issue 20) when a
person is still visible where no robot is drawn: the render stage's ``person_fraction``
above ``max_person_fraction`` (``person_visible``; switched by ``check_person_visible``). A
NaN fraction means not measured (a source of ``curation.person_visible.skip_sources``) and
never fails the check.

Stability erosion: a valid run shorter than ``⌊erosion_min_run_s · fps⌋`` frames that is
bounded by invalid frames becomes invalid. The episode's first and last frame count as
such a boundary (a 3-frame fragment before the first failure is as unusable as one between
two failures); an episode that is one valid run from start to end is never eroded.

Every invalid frame records each reason that applies (a frame can have several).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ego2robot.action.gaps import runs
from ego2robot.settings import section

NO_HAND = "no_hand"
IK_ERROR = "ik_error"
NOT_VISIBLE = "robot_not_visible"
SELF_COLLISION = "self_collision"
CROSS_ARM = "cross_arm_contacts"
MASK_TOO_LARGE = "robot_mask_too_large"
PERSON_VISIBLE = "person_visible"
UNSTABLE = "unstable_short_run"
L1_REASONS = (NO_HAND, IK_ERROR, NOT_VISIBLE, SELF_COLLISION, CROSS_ARM, MASK_TOO_LARGE, PERSON_VISIBLE, UNSTABLE)


@section("curation.l1")
@dataclass
class L1Settings:
    """The ``curation.l1`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    max_tracking_error_m: float
    min_robot_visible_px: int
    reject_self_collision: bool
    max_cross_arm_contacts: int
    max_robot_mask_fraction: float
    erosion_min_run_s: float
    small_gaps_detected: bool
    check_person_visible: bool
    max_person_fraction: float


def l1_settings(params: Mapping[str, Any] | L1Settings) -> L1Settings:
    """``params`` (the ``curation.l1`` section) typed; a typed one as it is."""
    return params if isinstance(params, L1Settings) else L1Settings.from_params(params)


@dataclass
class FrameFlags:
    """Per-frame validity and the reasons behind each invalid frame."""

    valid: np.ndarray  # (T,) bool
    reasons: dict[str, np.ndarray] = field(default_factory=dict)  # reason → (T,) bool

    def add(self, reason: str, invalid: np.ndarray) -> None:
        """Record ``reason`` on the frames of ``invalid`` and mark them invalid."""
        invalid = np.asarray(invalid, bool)
        self.reasons[reason] = self.reasons.get(reason, np.zeros_like(invalid)) | invalid
        self.valid = self.valid & ~invalid

    def reason_lists(self) -> list[list[str]]:
        """Per frame, the names of its reasons (empty for a valid frame)."""
        names = list(self.reasons)
        stacked = np.stack([self.reasons[n] for n in names], axis=1) if names else np.zeros((len(self.valid), 0), bool)
        return [[names[k] for k in np.flatnonzero(row)] for row in stacked]


def min_run_frames(erosion_min_run_s: float, fps: float) -> int:
    """⌊erosion_min_run_s · fps⌋ (A.5 stability erosion), with a tolerance for 0.3 · 30 = 8.999…"""
    return int(math.floor(erosion_min_run_s * fps + 1e-9))


def erode_short_runs(valid: np.ndarray, min_run: int) -> np.ndarray:
    """Frames of valid runs shorter than ``min_run`` that touch an invalid frame or an
    episode edge on both sides; a run covering the whole episode is kept (module doc)."""
    valid = np.asarray(valid, bool)
    eroded = np.zeros_like(valid)
    for start, end in runs(valid):
        if end - start < min_run and not (start == 0 and end == len(valid)):
            eroded[start:end] = True
    return eroded


def l1_flags(
    facts: dict[str, np.ndarray], hands: list[str], fps: float, params: L1Settings | Mapping[str, Any]
) -> FrameFlags:
    """L1 flags of one rendered episode.

    ``facts`` are the columns of ``frames.parquet`` as arrays (``detected_<hand>``,
    ``tracking_error_<hand>_m``, ``visible_pixels``, ``robot_mask_fraction``, ``self_contacts``,
    ``cross_arm_contacts``, ``person_fraction``, ``interpolated_<hand>``); ``hands`` the hands the episode follows; ``params`` is
    ``curation.l1``.
    """
    params = l1_settings(params)
    n = len(facts["visible_pixels"])
    flags = FrameFlags(np.ones(n, bool))
    detected = np.ones(n, bool)
    for hand in hands:
        seen = np.asarray(facts[f"detected_{hand}"], bool)
        if params.small_gaps_detected:
            seen = seen | np.asarray(facts[f"interpolated_{hand}"], bool)
        detected &= seen
    flags.add(NO_HAND, ~detected)
    ik_bad = np.zeros(n, bool)
    for hand in hands:
        error = np.asarray(facts[f"tracking_error_{hand}_m"], float)
        # A detected hand without an IK error has no arm following it (no base found).
        ik_bad |= detected & ~(error < params.max_tracking_error_m)
    flags.add(IK_ERROR, ik_bad)
    flags.add(NOT_VISIBLE, np.asarray(facts["visible_pixels"]) < params.min_robot_visible_px)
    if params.reject_self_collision:
        flags.add(SELF_COLLISION, np.asarray(facts["self_contacts"]) > 0)
    flags.add(CROSS_ARM, np.asarray(facts["cross_arm_contacts"]) > params.max_cross_arm_contacts)
    flags.add(MASK_TOO_LARGE, np.asarray(facts["robot_mask_fraction"]) > params.max_robot_mask_fraction)
    if params.check_person_visible:
        flags.add(PERSON_VISIBLE, np.asarray(facts["person_fraction"]) > params.max_person_fraction)
    flags.add(UNSTABLE, erode_short_runs(flags.valid, min_run_frames(params.erosion_min_run_s, fps)))
    return flags
