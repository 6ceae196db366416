"""Keyframes: up to K poses that cover the spatial extremes of a trajectory.

Greedy farthest-point sampling in pose space, seeded with the frames at the extremes of
each coordinate: each next keyframe is the frame farthest, in d = ‖Δp‖ + ℓ·Δθ (ℓ = 0.1 m
per rad), from every keyframe chosen so far. The first picks are the largest displacements
and orientation changes; later ones fill the trajectory in between.
"""

from __future__ import annotations

import numpy as np

ANGLE_WEIGHT = 0.1  # metres per radian in the pose distance


def _angles(R: np.ndarray, Rs: np.ndarray) -> np.ndarray:
    cos = (np.einsum("ij,tij->t", R, Rs) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def select_keyframes(positions: np.ndarray, rotations: np.ndarray, valid: np.ndarray, k: int) -> np.ndarray:
    """Indices (sorted) of at most ``k`` valid frames covering the trajectory's extremes."""
    frames = np.flatnonzero(valid)
    if len(frames) <= k:
        return frames
    p, R = positions[frames], rotations[frames]
    chosen: list[int] = []
    for axis in range(3):
        for index in (int(np.argmin(p[:, axis])), int(np.argmax(p[:, axis]))):
            if index not in chosen and len(chosen) < k:
                chosen.append(index)
    distance = np.full(len(frames), np.inf)
    for index in chosen:
        distance = np.minimum(distance, np.linalg.norm(p - p[index], axis=1) + ANGLE_WEIGHT * _angles(R[index], R))
    while len(chosen) < k:
        index = int(np.argmax(distance))
        if distance[index] <= 0:
            break
        chosen.append(index)
        distance = np.minimum(distance, np.linalg.norm(p - p[index], axis=1) + ANGLE_WEIGHT * _angles(R[index], R))
    return np.sort(frames[chosen])
