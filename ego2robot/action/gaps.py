"""Tracking gaps (App. A.1): short ones interpolated, long ones handed to the robot stage.

A gap is a run of frames where the hand was not detected. A gap of at most
``max_interp_frames`` frames with detections on both sides is *small*: its positions are
interpolated linearly and its orientations by SLERP. Every other gap — longer, or at the
start or end of the episode with no detection on one side — is *large*: the robot stage
fills it with the robot's home configuration and blends in and out over

    n = max(5, min(90, ⌈0.6 n_pos + 0.4 n_rot⌉)),   n_pos = Δp / 3.25 mm,  n_rot = Δθ / 1.08°

frames, Δp and Δθ being the TCP distance and rotation angle between the tracked pose at the
gap boundary and the home pose. The blend happens inside the gap, so tracked frames are
never altered.
"""

from __future__ import annotations

import math

import numpy as np

from ego2robot.action.filters import interpolate_positions, interpolate_rotations

NONE, SMALL, LARGE = "none", "small", "large"


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index ranges of the True runs of a boolean mask."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def classify_gaps(detected: np.ndarray, max_interp_frames: int) -> np.ndarray:
    """Per-frame label ``none`` (detected), ``small`` or ``large`` (see module docstring)."""
    detected = np.asarray(detected, dtype=bool)
    labels = np.full(len(detected), NONE, dtype=object)
    for start, end in runs(~detected):
        bounded = start > 0 and end < len(detected)
        labels[start:end] = SMALL if bounded and end - start <= max_interp_frames else LARGE
    return labels


def fill_small_gaps(
    positions: np.ndarray, rotations: np.ndarray, widths: np.ndarray, labels: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear position/width and SLERP orientation across the ``small`` gaps."""
    known = labels == NONE
    fill = labels == SMALL
    if not fill.any() or not known.any():
        return positions, rotations, widths
    positions = positions.copy()
    rotations = rotations.copy()
    widths = widths.copy()
    usable = known | fill
    positions[usable] = interpolate_positions(positions[usable], known[usable], np.flatnonzero(usable))
    rotations[usable] = interpolate_rotations(rotations[usable], known[usable], np.flatnonzero(usable))
    widths[usable] = interpolate_positions(widths[usable, None], known[usable], np.flatnonzero(usable))[:, 0]
    return positions, rotations, widths


def home_blend_frames(
    delta_position_m: float,
    delta_angle_rad: float,
    *,
    min_frames: int,
    max_frames: int,
    position_weight: float,
    rotation_weight: float,
    position_step_m: float,
    rotation_step_deg: float,
) -> int:
    """Blend length n = max(5, min(90, ⌈0.6 Δp/3.25 mm + 0.4 Δθ/1.08°⌉)) (App. A.1)."""
    n_pos = delta_position_m / position_step_m
    n_rot = math.degrees(delta_angle_rad) / rotation_step_deg
    return int(max(min_frames, min(max_frames, math.ceil(position_weight * n_pos + rotation_weight * n_rot - 1e-9))))


def _ease(k: np.ndarray) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(k, 0.0, 1.0))


def blend_gaps_to_home(
    values: np.ndarray,
    large: np.ndarray,
    home: np.ndarray,
    blend_frames: list[tuple[int, int]],
) -> np.ndarray:
    """Fill each large gap of a (T, D) trajectory (e.g. joint positions) with ``home``,
    easing out of the tracked value before the gap over ``n_in`` frames and back into the
    tracked value after it over ``n_out`` frames (cosine ease), all inside the gap.

    ``blend_frames[i] = (n_in, n_out)`` for the i-th large gap of ``runs(large)``; a gap
    too short for both is shared between them in proportion.
    """
    values = np.asarray(values, dtype=np.float64).copy()
    home = np.asarray(home, dtype=np.float64)
    gaps = runs(large)
    if len(blend_frames) != len(gaps):
        raise ValueError(f"blend_frames has {len(blend_frames)} entries for {len(gaps)} gaps")
    for (start, end), (n_in, n_out) in zip(gaps, blend_frames):
        length = end - start
        before = values[start - 1] if start > 0 else None
        after = values[end] if end < len(values) else None
        n_in = n_in if before is not None else 0
        n_out = n_out if after is not None else 0
        if n_in + n_out > length:
            total = n_in + n_out
            n_in = int(round(length * n_in / total))
            n_out = length - n_in
        values[start:end] = home
        if n_in:
            s = _ease(np.arange(1, n_in + 1) / (n_in + 1))[:, None]
            values[start : start + n_in] = (1 - s) * before + s * home
        if n_out:
            s = _ease(np.arange(1, n_out + 1) / (n_out + 1))[:, None]
            values[end - n_out : end] = (1 - s) * home + s * after
    return values
