"""Recorded hands moved onto the landmarker's (ego2robot.visual.masks.hand_calibration)."""

import numpy as np

from ego2robot.geometry.camera import project
from ego2robot.visual.masks.hand_calibration import CalibrationSettings, calibrate, fill_missing_maps, similarity_map

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
SETTINGS = CalibrationSettings(enabled=True, max_scale_change=0.5, max_shift_hand_sizes=1.0)


def _shift(dx: float) -> np.ndarray:
    A = np.eye(3)
    A[0, 2] = dx
    return A


def test_missing_maps_carry_scale_and_shift_about_each_frames_own_hand():
    # fitted: frame 2 scales by 0.8 and shifts the hand's centroid by +10 px, frame 6 by
    # 0.6 and +30 px; the hand's centroid moves 10 px right per frame meanwhile
    centroids = np.c_[100.0 + 10 * np.arange(8), np.full(8, 50.0)]

    def fitted(t: int, s: float, dx: float) -> np.ndarray:
        c = centroids[t]
        return np.array([[s, 0, c[0] + dx - s * c[0]], [0, s, c[1] - s * c[1]], [0, 0, 1.0]])

    maps = [None, None, fitted(2, 0.8, 10.0), None, None, None, fitted(6, 0.6, 30.0), None]
    out = fill_missing_maps(maps, centroids)
    assert out.shape == (8, 3, 3)
    np.testing.assert_allclose(out[:, 0, 0], [0.8, 0.8, 0.8, 0.75, 0.7, 0.65, 0.6, 0.6])
    moved = np.einsum("tij,tj->ti", out[:, :2, :2], centroids) + out[:, :2, 2]
    np.testing.assert_allclose(moved[:, 0] - centroids[:, 0], [10, 10, 10, 15, 20, 25, 30, 30])
    np.testing.assert_allclose(moved[:, 1], 50.0)
    np.testing.assert_allclose(out[2], maps[2])
    np.testing.assert_allclose(fill_missing_maps([None, None], centroids[:2]), np.tile(np.eye(3), (2, 1, 1)))


def _hand(centre: np.ndarray) -> np.ndarray:
    """A flat 21-joint hand, 9 cm across, facing the camera at ``centre``."""
    rng = np.random.default_rng(0)
    return centre + np.c_[rng.uniform(-0.045, 0.045, (21, 2)), np.zeros(21)]


def test_frames_without_a_detection_take_the_drift_of_their_neighbours():
    # The recorded hand projects 20 px → 40 px to the left of the picture's hand over the
    # episode (a drifting projection error) while it moves 2 cm per frame; the landmarker
    # misses it in the first frames.
    T = 12
    recorded = np.stack([_hand(np.array([0.02 * t - 0.1, 0.0, 0.5])) for t in range(T)])
    drift = np.linspace(20.0, 40.0, T)

    def seen(t: int) -> np.ndarray:  # the picture's hand: 0.75 × the projection about its centre, shifted
        uv = project(recorded[t], K)
        centre = uv[1:].mean(axis=0)
        return 0.75 * (uv - centre) + centre + [drift[t], 0.0]

    detected = [[seen(t)] if t >= 4 else [] for t in range(T)]
    hands = {"right": {"keypoints": recorded, "valid": np.ones(T, bool)}}
    moved, _, share = calibrate(hands, {}, detected, K, SETTINGS)
    assert share["right"] == (T - 4) / T
    error = [np.abs(project(moved["right"]["keypoints"][t], K) - seen(t)).max() for t in range(T)]
    # fitted frames land on the detection; the missed ones within the drift over the gap
    assert max(error[4:]) < 1e-6
    assert max(error[:4]) <= drift[4] - drift[0] + 1e-6
    # frame 4's matrix held as it is scales about the image origin: the hand, 80 px away by
    # frame 0, lands a quarter of that off
    A = similarity_map(project(recorded[4], K), seen(4))
    held = project(recorded[0], K) @ A[:2, :2].T + A[:2, 2]
    assert np.abs(held - seen(0)).max() > error[0] + 15
