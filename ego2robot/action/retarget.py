"""Hand keypoints → parallel-gripper pose and width (§3.1 Eq. 1–3, App. A.3).

With p_thumb, p_index, p_middle the fingertips (keypoints 4, 8, 12) and p_wrist keypoint 0:

    p_vf  = w_i p_index + w_m p_middle              (virtual fingertip, w = 0.7, 0.3)   Eq. 1
    p_tcp = (p_thumb + p_vf) / 2,   w = ‖p_thumb − p_vf‖                                   Eq. 2
    z = s (p_thumb − p_vf) / w      (jaw travel axis; s = +1 right hand, −1 left)           Eq. 3
    d = p_vf − p_wrist,   y = z × d / ‖z × d‖  (jaw-plane normal),   x = y × z  (approach)

R = [x y z] is right-handed and orthonormal by construction. When the pose is degenerate
(w < ``min_width`` or ‖z × d‖ < ``min_cross_norm``) the orientation is frozen to the last
valid estimate; frames before the first valid one take the first valid orientation.
The frame is the TCP frame of every robot model: a grasp pose is an IK target unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.errors import ShapeError

THUMB_TIP, INDEX_TIP, MIDDLE_TIP, WRIST = 4, 8, 12, 0
HAND_SIGN = {"right": 1.0, "left": -1.0}


@dataclass
class GraspTrajectory:
    """Per-frame gripper pose: ``position`` (T, 3), ``rotation`` (T, 3, 3) with columns
    x (approach), y (jaw-plane normal), z (jaw travel), ``width`` (T,), and ``frozen`` (T,)
    marking frames whose orientation was carried over from an earlier frame."""

    position: np.ndarray
    rotation: np.ndarray
    width: np.ndarray
    frozen: np.ndarray


def virtual_fingertip(keypoints: np.ndarray, index_weight: float, middle_weight: float) -> np.ndarray:
    """Eq. 1 on (..., 21, 3) keypoints → (..., 3)."""
    return index_weight * keypoints[..., INDEX_TIP, :] + middle_weight * keypoints[..., MIDDLE_TIP, :]


def grasp_frames(
    keypoints: np.ndarray,
    side: str,
    *,
    index_weight: float,
    middle_weight: float,
    min_width: float,
    min_cross_norm: float,
) -> GraspTrajectory:
    """Eq. 1–3 on a (T, 21, 3) keypoint sequence of the ``side`` hand (any one frame); the
    weights and thresholds are ``action.virtual_fingertip``, ``action.min_width_m`` and
    ``action.min_cross_norm_m`` (:func:`ego2robot.action.trajectory.grasp_settings`)."""
    keypoints = np.asarray(keypoints, dtype=np.float64)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3):
        raise ShapeError("keypoints", "(T, 21, 3)", keypoints.shape)
    if side not in HAND_SIGN:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    thumb = keypoints[:, THUMB_TIP]
    vf = virtual_fingertip(keypoints, index_weight, middle_weight)
    position = 0.5 * (thumb + vf)
    span = thumb - vf
    width = np.linalg.norm(span, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        z = HAND_SIGN[side] * span / width[:, None]
        d = vf - keypoints[:, WRIST]
        cross = np.cross(z, d)
        cross_norm = np.linalg.norm(cross, axis=-1)
        y = cross / cross_norm[:, None]
        x = np.cross(y, z)
    ok = (width >= min_width) & (cross_norm >= min_cross_norm) & np.isfinite(cross_norm)
    rotation = np.stack([x, y, z], axis=-1)
    frozen = ~ok
    valid_frames = np.flatnonzero(ok)
    if len(valid_frames):
        # Carry the last valid orientation forward; before the first, use the first.
        source = np.maximum.accumulate(np.where(ok, np.arange(len(ok)), -1))
        source[source < 0] = valid_frames[0]
        rotation = rotation[source]
    else:
        rotation = np.full_like(rotation, np.nan)
    return GraspTrajectory(position, rotation, width, frozen)
