"""The estimator's second look for small hands and its confirmation over time (issue 22):
cheap unit tests on small arrays, and a few frames of the real kitchen clip."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot import config
from ego2robot.errors import ConfigError
from ego2robot.hands.association import ConfirmSettings, confirm_recovered
from ego2robot.hands.detection import Detection
from ego2robot.hands.mediapipe_estimator import MediaPipeSettings, _from_rotated, _square, _tiles
from ego2robot.hands.segmentation import merge_short_pieces
from tests.helpers import SHARED_DATA
from tests.shipped_settings import shipped_settings

KITCHEN = SHARED_DATA / "ego_kitchen_grill.mp4"


def _hand(x: float, y: float, size: float = 30.0, recovered: bool = True) -> Detection:
    uv = np.array([x, y]) + np.linspace(0, size, 21)[:, None] * np.array([0.3, -1.0]) / 1.0
    uv[:, 0] -= uv[:, 0].min() - x  # the bounding box is size tall, the wrist at (x, y)
    return Detection(uv, "right", 0.9, np.zeros((21, 3)), recovered=recovered)


def test_a_recovered_detection_is_kept_only_when_its_neighbours_confirm_it():
    frames = [[] for _ in range(20)]
    frames[0] = [_hand(100, 200, recovered=False)]
    for t in (2, 3):  # continues the confident detection
        frames[t] = [_hand(100 + 5 * t, 200)]
    frames[10] = [_hand(400, 100)]  # alone: a pattern on the mat
    for t in range(12, 18):  # six frames of its own, no confident one: a hand the full frame never sees
        frames[t] = [_hand(300 + 2 * t, 300)]
    frames[13].append(_hand(600, 50))  # far from everything
    kept = confirm_recovered(frames, shipped_settings(ConfirmSettings, max_gap_frames=5, min_frames=5))
    counts = [len(d) for d in kept]
    assert counts[0] == 1 and counts[2] == counts[3] == 1
    assert counts[10] == 0
    assert all(counts[t] == 1 for t in range(12, 18))
    assert not any(np.allclose(d.keypoints_2d[0], [600, 50]) for d in kept[13])
    assert confirm_recovered(frames, shipped_settings(ConfirmSettings, min_frames=7))[12] == []


def test_keypoints_found_in_a_rotated_crop_map_back():
    width, height = 7, 5
    for k in (1, 2, 3):
        image = np.zeros((height, width), int)
        x, y = 5, 1
        image[y, x] = 1
        ry, rx = np.argwhere(np.rot90(image, k) == 1)[0]
        # pixel centres: (c + 0.5) in the rotated crop maps to (x + 0.5) in the crop
        uv, xyz = _from_rotated(
            np.array([[rx + 0.5, ry + 0.5]]), np.array([[rx + 0.5, ry + 0.5, 1.0]]), k, width, height
        )
        assert np.allclose(uv[0], [x + 0.5, y + 0.5]), k
        # a displacement (the camera-aligned shape) maps like the image's axes
        du, _ = _from_rotated(np.array([[rx + 1.5, ry + 0.5]]), np.zeros((1, 3)), k, width, height)
        _, d = _from_rotated(np.zeros((1, 2)), np.array([[1.0, 0.0, 0.0]]), k, width, height)
        assert np.allclose(du[0] - uv[0], d[0, :2]), k


def test_crops_and_tiles_stay_inside_the_frame():
    assert _square(np.array([5.0, 350.0]), 128, 640, 360) == (0, 232, 128, 360)
    assert _square(np.array([320.0, 180.0]), 1000, 640, 360) == (140, 0, 500, 360)
    tiles = _tiles(640, 360, 360)
    assert tiles[0][0] == 0 and tiles[-1][2] == 640 and all(b - a == 360 for a, _, b, _ in tiles)


def test_settings_check_the_rotations():
    assert shipped_settings(MediaPipeSettings, recover_rotations=[90, 270]).recover_rotations == (90, 270)
    params = config.load_params()
    params["hands"]["settings"]["builtin"]["recover_rotations"] = [45]
    with pytest.raises(ConfigError, match=r"hands\.settings\.builtin\.recover_rotations"):
        config.validate(params)


def test_short_pieces_join_their_neighbours_instead_of_being_dropped():
    pieces = [(0, 3), (3, 5), (5, 40), (40, 42), (42, 90)]
    merged = merge_short_pieces(pieces, 30)
    assert merged[0][0] == 0 and merged[-1][1] == 90 and all(b - a >= 30 for a, b in merged)
    assert all(a == b for (_, a), (b, _) in zip(merged, merged[1:]))
    assert merge_short_pieces([(0, 10)], 30) == []
    assert merge_short_pieces([(0, 40), (40, 80)], 30) == [(0, 40), (40, 80)]


@pytest.mark.skipif(not KITCHEN.is_file(), reason=f"real kitchen clip not found at {KITCHEN}")
def test_the_second_look_finds_the_small_hand_the_full_frame_misses():
    """Frames 144–160 of the kitchen clip: the cook's hand at the grill's edge, ~28 px
    across; the tracking landmarker on the full frame finds nothing there."""
    from ego2robot.hands.mediapipe_estimator import MediaPipeHands
    from ego2robot.io import video

    settings = config.load_params()["hands"]["settings"]["builtin"]
    estimator = MediaPipeHands(settings)
    try:
        found = [estimator(np.ascontiguousarray(f)) for f in video.iter_frames_at(KITCHEN, list(range(144, 161)))]
    finally:
        estimator.close()
    hits = [d for dets in found for d in dets]
    assert sum(bool(d) for d in found) >= 8
    assert all(d.recovered for d in hits)
    wrists = np.array([d.keypoints_2d[0] for d in hits])
    assert np.ptp(wrists, axis=0).max() < 80  # one hand, not scattered false positives
