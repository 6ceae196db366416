"""One hand's gripper trajectory for an episode: keypoints → world-frame, filtered, smoothed.

Order of operations (all in the world frame, since the ego camera moves with the head):

1. keypoints camera → world with ``T_world_cam``;
2. Eq. 1–3 on the detected frames (degenerate orientations frozen);
3. the velocity filter (Eq. 7) over the detected frames of each tracked segment;
4. small gaps filled (linear + SLERP), large gaps marked;
5. Savitzky–Golay on position and width and Gaussian SLERP on orientation, per segment
   (a segment is a run of frames between large gaps, so smoothing never bridges them);
6. camera-frame copies with the same frame's ``T_world_cam``.

Frames inside a large gap keep NaN pose and width and ``valid = False``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ego2robot.action import filters, gaps, retarget
from ego2robot.geometry.rotations import matrix_to_quat_wxyz
from ego2robot.settings import section


@section("action.virtual_fingertip")
@dataclass
class VirtualFingertipSettings:
    index_weight: float
    middle_weight: float


@section("action.velocity_filter")
@dataclass
class VelocityFilterSettings:
    median_factor: float
    pos_floor_m_per_s: float
    rot_floor_rad_per_s: float
    rounds: int


@section("action.smoothing")
@dataclass
class SmoothingSettings:
    savgol_window_frames: int
    savgol_order: int
    slerp_sigma_frames: float
    slerp_kernel_frames: int


@section("action.gaps")
@dataclass
class GapSettings:
    max_interp_frames: int


@section("action")
@dataclass
class ActionSettings:
    """The ``action`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    virtual_fingertip: VirtualFingertipSettings
    min_width_m: float
    min_cross_norm_m: float
    velocity_filter: VelocityFilterSettings
    smoothing: SmoothingSettings
    gaps: GapSettings


def grasp_settings(action: dict[str, Any]) -> dict[str, float]:
    """The keyword arguments of :func:`retarget.grasp_frames` from the ``action`` section (or
    the keys Eq. 1–3 read alone, :func:`ego2robot.config.grasp_params`, as Path B's segment
    step gets them)."""
    vf = VirtualFingertipSettings.from_params(action["virtual_fingertip"])
    return {
        "index_weight": vf.index_weight,
        "middle_weight": vf.middle_weight,
        "min_width": float(action["min_width_m"]),
        "min_cross_norm": float(action["min_cross_norm_m"]),
    }


@dataclass
class HandTrajectory:
    """Per-frame gripper trajectory of one hand (T frames)."""

    side: str
    detected: np.ndarray  # (T,) the hand was detected/annotated (before any filling)
    valid: np.ndarray  # (T,) a pose is available (detected or small gap)
    gap: np.ndarray  # (T,) 'none' | 'small' | 'large'
    position: np.ndarray  # (T, 3) world
    rotation: np.ndarray  # (T, 3, 3) world, columns x approach, y normal, z jaw travel
    width: np.ndarray  # (T,)
    position_cam: np.ndarray  # (T, 3)
    rotation_cam: np.ndarray  # (T, 3, 3)
    frozen: np.ndarray  # (T,) orientation carried over (degenerate Eq. 3)
    filtered: np.ndarray  # (T,) replaced by the velocity filter

    @property
    def quat(self) -> np.ndarray:
        return _quats(self.rotation, self.valid)

    @property
    def quat_cam(self) -> np.ndarray:
        return _quats(self.rotation_cam, self.valid)


def _quats(rotation: np.ndarray, valid: np.ndarray) -> np.ndarray:
    out = np.full((len(rotation), 4), np.nan)
    if valid.any():
        out[valid] = filters.hemisphere_align(matrix_to_quat_wxyz(rotation[valid]))
    return out


def keypoints_to_world(keypoints_cam: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """(T, 21, 3) camera-frame keypoints → world frame with each frame's camera pose."""
    return np.einsum("tij,tkj->tki", T_world_cam[:, :3, :3], keypoints_cam) + T_world_cam[:, None, :3, 3]


def align_hand(
    keypoints_cam: np.ndarray,
    detected: np.ndarray,
    T_world_cam: np.ndarray,
    side: str,
    fps: float,
    params: dict[str, Any] | ActionSettings,
) -> HandTrajectory:
    """Run steps 1–6 of the module docstring with ``params`` = params.yaml's ``action``
    (the section or its typed object)."""
    s = params if isinstance(params, ActionSettings) else ActionSettings.from_params(params)
    n = len(keypoints_cam)
    detected = np.asarray(detected, bool) & np.isfinite(keypoints_cam).all(axis=(1, 2))
    world = keypoints_to_world(np.nan_to_num(keypoints_cam), T_world_cam)
    position = np.full((n, 3), np.nan)
    rotation = np.full((n, 3, 3), np.nan)
    width = np.full(n, np.nan)
    frozen = np.zeros(n, bool)
    filtered = np.zeros(n, bool)
    vf = s.virtual_fingertip
    if detected.any():
        grasp = retarget.grasp_frames(
            world[detected],
            side,
            index_weight=vf.index_weight,
            middle_weight=vf.middle_weight,
            min_width=s.min_width_m,
            min_cross_norm=s.min_cross_norm_m,
        )
        position[detected], rotation[detected], width[detected] = grasp.position, grasp.rotation, grasp.width
        frozen[detected] = grasp.frozen
    labels = gaps.classify_gaps(detected, s.gaps.max_interp_frames)
    vel = s.velocity_filter
    smooth = s.smoothing
    for start, end in gaps.runs(labels != gaps.LARGE):
        frames = np.flatnonzero(detected[start:end]) + start
        p, R, replaced = filters.velocity_filter(
            position[frames],
            rotation[frames],
            fps,
            frames,
            factor=vel.median_factor,
            position_floor_per_s=vel.pos_floor_m_per_s,
            rotation_floor_per_s=vel.rot_floor_rad_per_s,
            rounds=vel.rounds,
        )
        position[frames], rotation[frames] = p, R
        filtered[frames] = replaced
    position, rotation, width = gaps.fill_small_gaps(position, rotation, width, labels)
    for start, end in gaps.runs(labels != gaps.LARGE):
        segment = slice(start, end)
        position[segment] = filters.savgol(position[segment], smooth.savgol_window_frames, smooth.savgol_order)
        width[segment] = np.maximum(
            filters.savgol(width[segment], smooth.savgol_window_frames, smooth.savgol_order), 0.0
        )
        rotation[segment] = filters.gaussian_slerp(
            rotation[segment], smooth.slerp_sigma_frames, smooth.slerp_kernel_frames
        )
    valid = labels != gaps.LARGE
    R_wc = T_world_cam[:, :3, :3]
    position_cam = np.einsum("tji,tj->ti", R_wc, position - T_world_cam[:, :3, 3])
    rotation_cam = np.einsum("tji,tjk->tik", R_wc, rotation)
    return HandTrajectory(
        side, detected, valid, labels, position, rotation, width, position_cam, rotation_cam, frozen, filtered
    )
