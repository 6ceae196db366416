"""A MuJoCo camera that images exactly like an OpenCV pinhole camera (K, T_world_cam).

MuJoCo's intrinsic camera mode takes a sensor size and a resolution; with the sensor size
set to the image size in pixels, one length unit is one pixel and ``cam_intrinsic`` holds
(fx, fy, principal offset x, principal offset y) in pixels. The offset is measured from the
image centre with the opposite sign of OpenCV's: for OpenCV's principal point (cx, cy), where
the centre of pixel (u, v) sits at (u, v), the offset is (−(cx − (W − 1)/2), −(cy − (H − 1)/2))
(checked by rendering markers: projections agree within 0.5 px, tests/test_render_camera.py).
The camera pose: MuJoCo cameras look along −z with y up, so R_world_cam_mj = R_world_cam_cv ·
diag(1, −1, −1).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ego2robot.geometry.camera import CV_TO_MUJOCO
from ego2robot.geometry.rotations import matrix_to_quat_wxyz


def set_camera(
    model: mujoco.MjModel, camera: int, K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int
) -> None:
    """Configure camera ``camera`` (a worldbody camera) to K and the OpenCV pose."""
    model.cam_resolution[camera] = (width, height)
    model.cam_sensorsize[camera] = (width, height)
    model.cam_intrinsic[camera] = (K[0, 0], K[1, 1], -(K[0, 2] - (width - 1) / 2), -(K[1, 2] - (height - 1) / 2))
    model.cam_pos[camera] = T_world_cam[:3, 3]
    model.cam_quat[camera] = matrix_to_quat_wxyz(T_world_cam[:3, :3] @ CV_TO_MUJOCO)


def pixel_rays(K: np.ndarray, T_world_cam: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Unit world-frame directions of the rays through (N, 2) pixel centres."""
    homogeneous = np.concatenate([pixels, np.ones((len(pixels), 1))], axis=1)
    rays = homogeneous @ np.linalg.inv(K).T
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return rays @ T_world_cam[:3, :3].T
