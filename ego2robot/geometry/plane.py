"""A world plane seen by a camera: the z-depth of n·x = c along each pixel's ray (OpenCV
camera frame, ``T_world_cam`` the camera's pose). Scene depth's support plane
(:mod:`ego2robot.visual.depth`) and its file's reader (:mod:`ego2robot.io.visual`) use it."""

from __future__ import annotations

import numpy as np


def plane_depth(
    normal: np.ndarray, offset: float, K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int
) -> np.ndarray:
    """(H, W) z-depth of the plane n·x = offset seen by the camera (+inf where missed).

    The ray through pixel (u, v) is o + z·R·r with r = K⁻¹(u, v, 1)ᵀ (so its parameter is
    the z-depth itself); on the plane n·(o + z R r) = c, hence z = (c − n·o) / ((Rᵀn)·r).
    """
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    return plane_depth_at(normal, offset, K, T_world_cam, u, v)


def plane_depth_at(
    normal: np.ndarray, offset: float, K: np.ndarray, T_world_cam: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """:func:`plane_depth` at the pixels (u, v) only (Eq. 9 needs it under the gripper)."""
    x = (np.asarray(u, float) - K[0, 2]) / K[0, 0]
    y = (np.asarray(v, float) - K[1, 2]) / K[1, 1]
    m = T_world_cam[:3, :3].T @ np.asarray(normal, float)
    numerator = offset - float(np.asarray(normal, float) @ T_world_cam[:3, 3])
    with np.errstate(divide="ignore", invalid="ignore"):
        z = numerator / (m[0] * x + m[1] * y + m[2])
    z[~np.isfinite(z) | (z <= 0)] = np.inf
    return z.astype(np.float32)
