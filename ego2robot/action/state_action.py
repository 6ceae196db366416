"""The exported robot state and camera-frame action of one episode (App. C), two arms always.

Inputs are what the render stage reached, per hand (``tables.HANDS`` order, left then right):
``T_world_tcp`` (T, 2, 4, 4) and the pad opening ``w`` (T, 2), NaN where no arm follows that
hand; and the camera poses ``T_world_cam`` (T, 4, 4).

State per arm and frame, in the camera frame of that frame (7 values):

    T_cam_tcp = T_world_cam⁻¹ · T_world_tcp,   state = [p_cam (3), rotvec(R_cam_tcp) (3), w (1)]

Action per arm and step (7 values) is :func:`ego2robot.action.camera_actions.relative_eef_actions`
over the *selected* frames (the export's subsampled sequence), so step k describes the motion
from selected frame k to k + 1 in the camera frame of frame k; the last step of a sequence is
zero motion with the last opening. Arms with no pose are zeros with ``arm_valid`` false, which
keeps every dataset at one fixed shape (14 + 14 values).

It lives with the actions, below the stages that use it: curation's L2 statistics read the
full-rate state and action, and the export writes them at the selected frames; neither of
those packages imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ego2robot.action.camera_actions import relative_eef_actions
from ego2robot.action.gaps import runs
from ego2robot.errors import ShapeError
from ego2robot.geometry.camera import invert_transform

ARM_VALUES = 7  # per arm: 3 position/Δp, 3 rotation vector, 1 gripper


@dataclass
class StateAction:
    """State, action and per-arm validity of a sequence of frames (see the module doc)."""

    state: np.ndarray  # (n, 14)
    action: np.ndarray  # (n, 14)
    arm_valid: np.ndarray  # (n, 2) bool
    R_cam_tcp: np.ndarray  # (n, 2, 3, 3), NaN where the arm is not valid


def state_action(tcp_world: np.ndarray, width: np.ndarray, T_world_cam: np.ndarray) -> StateAction:
    """State and action of the frames given, in order (pass the selected frames only)."""
    n = len(T_world_cam)
    if tcp_world.shape != (n, 2, 4, 4) or width.shape != (n, 2) or T_world_cam.shape != (n, 4, 4):
        raise ShapeError(
            "state_action inputs", f"({n},2,4,4), ({n},2), ({n},4,4)", (tcp_world.shape, width.shape, T_world_cam.shape)
        )
    state = np.zeros((n, 2 * ARM_VALUES))
    action = np.zeros((n, 2 * ARM_VALUES))
    arm_valid = np.isfinite(tcp_world).all(axis=(2, 3)) & np.isfinite(width)
    R_cam_tcp = np.full((n, 2, 3, 3), np.nan)
    T_cam_world = invert_transform(T_world_cam) if n else T_world_cam
    for arm in range(2):
        ok = arm_valid[:, arm]
        if not ok.any():
            continue
        T_cam_tcp = T_cam_world[ok] @ tcp_world[ok, arm]
        cols = slice(arm * ARM_VALUES, (arm + 1) * ARM_VALUES)
        state[ok, cols.start : cols.start + 3] = T_cam_tcp[:, :3, 3]
        state[ok, cols.start + 3 : cols.start + 6] = Rotation.from_matrix(T_cam_tcp[:, :3, :3]).as_rotvec()
        state[ok, cols.start + 6] = width[ok, arm]
        R_cam_tcp[ok, arm] = T_cam_tcp[:, :3, :3]
        # Actions only inside runs where the arm has a pose; a step into a gap is zero motion.
        for start, end in runs(ok):
            sl = slice(start, end)
            action[sl, cols] = relative_eef_actions(
                T_world_cam[sl], tcp_world[sl, arm, :3, 3], tcp_world[sl, arm, :3, :3], width[sl, arm]
            )
    return StateAction(state, action, arm_valid, R_cam_tcp)


def rotation_chart(R: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(n, 3) continuous coordinates of rotations ``R`` (n, 3, 3): rotvec(R_ref⁻¹ R_t) with
    R_ref the first valid rotation. Unlike rotvec(R_t) itself, this does not jump where the
    rotation angle crosses π, so finite differences of it measure angular motion (used by the
    L2 sudden-change filter on the state). NaN where not ``valid``."""
    out = np.full((len(R), 3), np.nan)
    if not valid.any():
        return out
    R_ref = R[np.argmax(valid)]
    out[valid] = Rotation.from_matrix(np.einsum("ji,tjk->tik", R_ref, R[valid])).as_rotvec()
    return out
