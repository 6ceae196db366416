"""Outlier removal and smoothing of gripper trajectories (App. A.3).

Velocity filter (Eq. 7): with v_t = ‖p_t − p_{t−1}‖ over consecutive frames,
τ = max(k · median(v), floor / fps); frames whose v_t exceeds τ are replaced by linear
interpolation from the frames that pass, and the whole test is run ``rounds`` times
(a displaced run of frames is caught from its edges inward). Rotations use the geodesic
angle between consecutive orientations with their own floor.

Smoothing: Savitzky–Golay on positions and widths (window min(21, n), made odd, order
min(3, window − 1)); orientations by a Gaussian-weighted rotation average over a 21-frame
kernel (σ = 10 frames). The weighted average is the chordal L2 mean of the hemisphere-
aligned quaternions (``scipy.spatial.transform.Rotation.mean``), which is what a Gaussian-
weighted SLERP converges to for the small spreads inside one kernel.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def hemisphere_align(quats_wxyz: np.ndarray) -> np.ndarray:
    """Flip q_t → −q_t whenever q_t · q_{t−1} < 0 (sequential hemisphere correction)."""
    q = np.array(quats_wxyz, dtype=np.float64, copy=True)
    for t in range(1, len(q)):
        if q[t] @ q[t - 1] < 0:
            q[t] = -q[t]
    return q


def step_angles(rotations: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between consecutive rotations; (T, 3, 3) → (T − 1,)."""
    relative = np.einsum("tji,tjk->tik", rotations[:-1], rotations[1:])
    cos = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(cos)


def _outliers(speeds: np.ndarray, factor: float, floor: float) -> np.ndarray:
    """Frames t ≥ 1 whose incoming step exceeds max(factor · median, floor)."""
    if len(speeds) == 0:
        return np.zeros(1, bool)
    threshold = max(factor * float(np.median(speeds)), floor)
    return np.concatenate([[False], speeds > threshold])


def interpolate_positions(values: np.ndarray, keep: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Replace rows where ``keep`` is False by linear interpolation over kept rows at times
    ``t`` (frame indices; default 0..T−1)."""
    t = np.arange(len(values)) if t is None else np.asarray(t, dtype=np.float64)
    out = values.astype(np.float64, copy=True)
    if keep.sum() == 0:
        return out
    for column in range(values.shape[1]):
        out[~keep, column] = np.interp(t[~keep], t[keep], values[keep, column])
    return out


def interpolate_rotations(rotations: np.ndarray, keep: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Replace rotations where ``keep`` is False by SLERP between kept neighbours at times
    ``t`` (held constant beyond the first/last kept frame)."""
    t = np.arange(len(rotations), dtype=np.float64) if t is None else np.asarray(t, dtype=np.float64)
    kept_index = np.flatnonzero(keep)
    kept = t[kept_index]
    if len(kept) == 0 or keep.all():
        return rotations.copy()
    if len(kept) == 1:
        return np.repeat(rotations[kept_index], len(rotations), axis=0)
    slerp = Slerp(kept, Rotation.from_matrix(rotations[kept_index]))
    out = rotations.copy()
    out[~keep] = slerp(np.clip(t[~keep], kept[0], kept[-1])).as_matrix()
    return out


def velocity_filter(
    positions: np.ndarray,
    rotations: np.ndarray,
    fps: float,
    frames: np.ndarray | None = None,
    *,
    factor: float,
    position_floor_per_s: float,
    rotation_floor_per_s: float,
    rounds: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 7 on samples at frame indices ``frames`` (default consecutive); steps across
    skipped frames are divided by the number of frames they span. Returns the filtered
    positions and rotations and the mask of samples that were replaced."""
    positions = np.asarray(positions, dtype=np.float64).copy()
    rotations = np.asarray(rotations, dtype=np.float64).copy()
    t = np.arange(len(positions), dtype=np.float64) if frames is None else np.asarray(frames, dtype=np.float64)
    replaced = np.zeros(len(positions), bool)
    for _ in range(rounds):
        if len(positions) < 3:
            break
        span = np.diff(t)
        speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / span
        bad_position = _outliers(speeds, factor, position_floor_per_s / fps)
        bad_rotation = _outliers(step_angles(rotations) / span, factor, rotation_floor_per_s / fps)
        if bad_position.any():
            positions = interpolate_positions(positions, ~bad_position, t)
        if bad_rotation.any():
            rotations = interpolate_rotations(rotations, ~bad_rotation, t)
        replaced |= bad_position | bad_rotation
    return positions, rotations, replaced


def savgol(values: np.ndarray, window: int, order: int) -> np.ndarray:
    """Savitzky–Golay along time with window min(window, n) (odd) and order < window."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    w = min(window, n)
    if w % 2 == 0:
        w -= 1
    if w < 3:
        return values.copy()
    # Imported here, not at the top: scipy.signal costs about 3 s of CPU to import, and most
    # jobs that import this module (render, curation, export) never smooth.
    from scipy.signal import savgol_filter

    return savgol_filter(values, w, min(order, w - 1), axis=0, mode="interp")


def gaussian_slerp(rotations: np.ndarray, sigma: float, kernel: int) -> np.ndarray:
    """Gaussian-weighted rotation average over a centred ``kernel``-frame window."""
    rotations = np.asarray(rotations, dtype=np.float64)
    n = len(rotations)
    if n < 2:
        return rotations.copy()
    half = kernel // 2
    quats = hemisphere_align(Rotation.from_matrix(rotations).as_quat())
    offsets = np.arange(-half, half + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    out = np.empty_like(rotations)
    for t in range(n):
        lo, hi = max(0, t - half), min(n, t + half + 1)
        w = weights[lo - t + half : hi - t + half]
        out[t] = Rotation.from_quat(quats[lo:hi]).mean(weights=w).as_matrix()
    return out
