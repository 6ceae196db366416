"""Depth-aware compositing of the rendered robot into the inpainted frame (Eq. 9, App. A.4).

    M_arm       = M_robot ∧ ¬M_gripper                       (arm body: always drawn)
    M_hand⁺     = dilate(M_hand, 5 × 5, 1 iteration)
    M_grip_vis  = M_gripper ∧ ¬(D_scene < D_sim ∧ ¬M_hand⁺)   (gripper hidden behind nearer scene,
                                                               except where the hand was)
    I_out       = I_sim on M_arm ∪ M_grip_vis, else I_inpainted

Inside the dilated hand mask the scene depth is the human hand's own depth (or the
inpainted guess of what was behind it), which must never occlude the gripper that replaces
it; elsewhere a nearer scene surface (an object the gripper reaches behind) does.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.settings import section


@section("composite")
@dataclass
class CompositeSettings:
    """The ``composite`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    hand_mask_dilation_kernel_px: int  # the hand mask dilated with a kernel × kernel square
    hand_mask_dilation_iterations: int  # dilation iterations
    depth_margin_m: float  # a gripper pixel is hidden only where D_scene < D_sim − margin


def dilate_hand_mask(hand_mask: np.ndarray, kernel: int, iterations: int) -> np.ndarray:
    element = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel, kernel))
    return cv2.dilate(hand_mask.astype(np.uint8), element, iterations=iterations) > 0


def composite_depth_aware(
    inpainted: np.ndarray,
    rendered: np.ndarray,
    robot_mask: np.ndarray,
    gripper_mask: np.ndarray,
    scene_depth: np.ndarray,
    render_depth: np.ndarray,
    hand_mask: np.ndarray,
    kernel: int,
    iterations: int,
    margin: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9 for one frame: the composited RGB and the mask of robot pixels shown.

    ``margin`` (m): a gripper pixel counts as behind the scene only where
    D_scene < D_sim − margin, which keeps depth noise from eating the gripper's edges.
    """
    H, W = robot_mask.shape
    for name, array in (("inpainted", inpainted), ("rendered", rendered)):
        if array.shape != (H, W, 3):
            raise ShapeError(name, f"({H}, {W}, 3)", array.shape)
    # M_arm ∪ M_grip_vis = M_robot minus the gripper pixels that are occluded: only the
    # gripper's pixels need the depth test, so it runs on those alone.
    shown = robot_mask.copy()
    grip = np.flatnonzero(gripper_mask & robot_mask)
    if grip.size:
        behind = scene_depth.ravel()[grip] < render_depth.ravel()[grip] - margin
        if behind.any():
            hand = dilate_hand_mask(hand_mask, kernel, iterations).ravel()[grip]
            shown.ravel()[grip[behind & ~hand]] = False
    out = inpainted.copy()
    np.copyto(out, rendered, where=shown[..., None])
    return out, shown
