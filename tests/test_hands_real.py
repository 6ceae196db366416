"""The built-in hand estimator on a real recording (../shared/data): detection and
handedness, then association, lift and temporal optimisation, against the reference joints."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ego2robot import config
from ego2robot.geometry.camera import intrinsics_from_fovy
from ego2robot.hands.association import JumpFilterSettings, NamingSettings, associate, jump_filter
from ego2robot.hands.detection import lift_assigned
from ego2robot.hands.temporal import TemporalSettings, optimise_track
from ego2robot.io import video
from tests.helpers import SHARED_DATA

VIDEO, JOINTS = SHARED_DATA / "human_hand_video.mp4", SHARED_DATA / "human_hand_joints_right.npy"
pytestmark = pytest.mark.skipif(not VIDEO.is_file(), reason=f"real test recording not found at {VIDEO}")
PARAMS = config.load_params()


def similarity_error(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-joint distance after the best similarity transform of ``points`` onto ``reference``."""
    a, b = points - points.mean(0), reference - reference.mean(0)
    rotation, _ = Rotation.align_vectors(b, a)
    rotated = rotation.apply(a)
    scale = float((rotated * b).sum() / (rotated * rotated).sum())
    return np.linalg.norm(scale * rotated - b, axis=1)


@pytest.fixture(scope="module")
def tracked():
    from ego2robot.hands.mediapipe_estimator import MediaPipeHands

    estimator = MediaPipeHands(PARAMS["hands"]["settings"].get("builtin"))
    frames = [estimator(frame) for frame in video.iter_frames(VIDEO)]
    estimator.close()
    info = video.video_info(VIDEO)
    return frames, intrinsics_from_fovy(info.width, info.height, PARAMS["hands"]["default_fovy_deg"])


def test_the_right_hand_is_found_and_labelled_right(tracked):
    frames, _ = tracked
    assert len(frames) == 621
    right = np.mean([any(d.label == "right" for d in dets) for dets in frames])
    assert right >= 0.95


def test_optimised_track_keeps_its_bones_and_matches_the_reference_shape(tracked):
    frames, K = tracked
    n = len(frames)
    h = PARAMS["hands"]
    track = associate(frames, None, NamingSettings.from_params(h["labels"]))
    initial, uv, conf = lift_assigned(track, "right", K)
    keep = jump_filter(
        initial[:, 0], np.isfinite(initial).all(axis=(1, 2)), JumpFilterSettings.from_params(h["jump_filter"])
    )
    initial[~keep] = np.nan
    optimised = optimise_track(initial, uv, conf, K, TemporalSettings.from_params(h["temporal"]))
    bones = [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 4),
        (5, 6),
        (6, 7),
        (7, 8),
        (9, 10),
        (10, 11),
        (11, 12),
        (0, 5),
        (0, 9),
        (0, 17),
    ]
    for a, b in bones:
        length = np.linalg.norm(optimised[:, b] - optimised[:, a], axis=1)
        assert length.std() / length.mean() < 0.05, (a, b)
    reference = np.load(JOINTS)
    errors = np.concatenate([similarity_error(optimised[t] - optimised[t, 0], reference[t]) for t in range(n)])
    assert np.median(errors) < 0.015
