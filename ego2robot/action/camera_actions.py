"""The camera-frame relative end-effector action of App. C (7 values per arm and step).

With T_we(t) the EEF pose in the world and T_wc(t) the camera pose, the EEF in the camera
is T_ce = T_wc⁻¹ T_we, with rotation R_ce. The step t → t+1 expressed in the EEF frame is

    Δp_ee = R_we(t)ᵀ (p_we(t+1) − p_we(t)),      ΔR_ee = R_we(t)ᵀ R_we(t+1),

and App. C moves it into the camera frame of time t:

    Δp_cc = R_ce Δp_ee,        ΔR_cc = R_ce ΔR_ee R_ceᵀ.

(Equivalently Δp_cc = R_wc(t)ᵀ Δp_world and ΔR_cc = R_wc(t)ᵀ ΔR_world R_wc(t).) The action is
[Δp_cc (3), rotvec(ΔR_cc) (3), gripper width at t+1 (1)]. The last frame has no successor:
its Δ is zero and its gripper value the last width.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ego2robot.errors import ShapeError


def relative_eef_actions(
    T_world_cam: np.ndarray, position: np.ndarray, rotation: np.ndarray, gripper: np.ndarray
) -> np.ndarray:
    """(T, 7) camera-frame relative actions from world-frame EEF poses (see module doc)."""
    n = len(position)
    if T_world_cam.shape != (n, 4, 4) or rotation.shape != (n, 3, 3) or np.shape(gripper) != (n,):
        raise ShapeError("relative_eef_actions inputs", f"({n},4,4), ({n},3), ({n},3,3), ({n},)", T_world_cam.shape)
    actions = np.zeros((n, 7))
    actions[:, 6] = gripper
    if n < 2:
        return actions
    R_wc = T_world_cam[:-1, :3, :3]
    R_we, R_we_next = rotation[:-1], rotation[1:]
    R_ce = np.einsum("tji,tjk->tik", R_wc, R_we)
    dp_ee = np.einsum("tji,tj->ti", R_we, position[1:] - position[:-1])
    dR_ee = np.einsum("tji,tjk->tik", R_we, R_we_next)
    actions[:-1, :3] = np.einsum("tij,tj->ti", R_ce, dp_ee)
    dR_cc = R_ce @ dR_ee @ np.swapaxes(R_ce, 1, 2)
    actions[:-1, 3:6] = Rotation.from_matrix(dR_cc).as_rotvec()
    actions[:-1, 6] = gripper[1:]
    return actions
