"""The shared homography tracker against homographies known by construction."""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.visual.homography import FrameTracker, TrackerSettings

SIZE = (160, 240)  # (h, w) of a frame


def _texture(seed: int, shape: tuple[int, int]) -> np.ndarray:
    """Blurred random grey levels spread to 0…255: corners everywhere, no flat areas."""
    texture = cv2.GaussianBlur(np.random.default_rng(seed).uniform(0, 255, shape), (0, 0), 2.0)
    return cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _view(angle_deg: float, shift: tuple[float, float], tilt: float) -> np.ndarray:
    """3×3 map from a 400 × 600 texture's pixels into a frame looking at its middle."""
    a = np.radians(angle_deg)
    centre = np.array([[1, 0, -300], [0, 1, -200], [0, 0, 1]], float)  # texture middle → origin
    rotate = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [tilt, 0, 1]])
    place = np.array([[1, 0, SIZE[1] / 2 + shift[0]], [0, 1, SIZE[0] / 2 + shift[1]], [0, 0, 1]])
    return place @ rotate @ centre


def _frames(views: list[np.ndarray], seed: int = 0) -> np.ndarray:
    texture = _texture(seed, (400, 600))
    return np.stack([cv2.warpPerspective(texture, A, SIZE[::-1], flags=cv2.INTER_LINEAR) for A in views])


def _max_error_px(H: np.ndarray, truth: np.ndarray) -> float:
    """Largest distance between where H and the true homography send a grid of pixels."""
    ys, xs = np.mgrid[10 : SIZE[0] - 10 : 10, 10 : SIZE[1] - 10 : 10]
    points = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)[:, None]
    return float(np.abs(cv2.perspectiveTransform(points, H) - cv2.perspectiveTransform(points, truth)).max())


def test_recovers_a_known_homography_in_both_directions():
    views = [_view(0, (0, 0), 0), _view(3, (6, -4), 1e-4)]
    truth = views[1] @ np.linalg.inv(views[0])  # x_1 ~ truth x_0
    tracker = FrameTracker(_frames(views), np.zeros((2, *SIZE), bool), TrackerSettings())
    assert _max_error_px(tracker.homography(0, 1), truth) < 0.25
    assert _max_error_px(tracker.homography(1, 0), np.linalg.inv(truth)) < 0.25
    # warping frame 0 with H lands it on frame 1
    frames = tracker.grey
    warped = cv2.warpPerspective(frames[0], tracker.homography(0, 1), SIZE[::-1])
    inside = cv2.warpPerspective(np.ones(SIZE, np.uint8), truth, SIZE[::-1]) > 0
    inside = cv2.erode(inside.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert np.median(np.abs(warped.astype(int) - frames[1].astype(int))[inside]) < 3


def test_chained_steps_reach_distant_frames():
    # the camera turns 1.5° and pans 8 px a frame: 10.5° and 56 px between the ends
    views = [_view(1.5 * k, (-8.0 * k, 3.0 * k), 0) for k in range(8)]
    tracker = FrameTracker(_frames(views, seed=1), np.zeros((8, *SIZE), bool), TrackerSettings())
    truth = views[7] @ np.linalg.inv(views[0])
    assert _max_error_px(tracker.fit(0, 7, np.eye(3)), truth) > 10  # out of reach of a direct track
    assert _max_error_px(tracker.chained(0, 7), truth) < 3  # the steps' errors add up, but
    assert _max_error_px(tracker.homography(0, 7), truth) < 1  # seeded by them the track gets there
    assert _max_error_px(tracker.homography(7, 0), np.linalg.inv(truth)) < 1


def test_an_excluded_occluder_does_not_pull_the_fit():
    views = [_view(0, (0, 0), 0), _view(2, (5, 3), 0)]
    frames = _frames(views, seed=2)
    patch = _texture(3, (60, 80))
    exclude = np.zeros((2, *SIZE), bool)
    for t, (y, x) in enumerate([(40, 40), (70, 120)]):  # a textured block moving on its own
        frames[t, y : y + 60, x : x + 80] = patch
        exclude[t, y : y + 60, x : x + 80] = True
    truth = views[1] @ np.linalg.inv(views[0])
    for drop in (False, True):
        settings = TrackerSettings(min_tracks=25, min_inliers=25, drop_excluded_landings=drop)
        tracker = FrameTracker(frames, exclude, settings)
        points = tracker.corners(0)
        assert not exclude[0][points[:, 0, 1].round().astype(int), points[:, 0, 0].round().astype(int)].any()
        assert _max_error_px(tracker.homography(0, 1), truth) < 0.25


def test_too_few_tracks_give_no_homography():
    frames = _frames([_view(0, (0, 0), 0)] * 3)
    frames[1] = 128  # flat: no corners
    tracker = FrameTracker(frames, np.zeros((3, *SIZE), bool), TrackerSettings())
    assert tracker.homography(1, 2) is None
    assert np.array_equal(tracker.step(1), np.eye(3))  # a failed step chains as the identity
    everything = np.ones((3, *SIZE), bool)
    assert FrameTracker(frames, everything, TrackerSettings()).homography(0, 2) is None  # all excluded
    assert FrameTracker(frames, np.zeros((3, *SIZE), bool), TrackerSettings(min_inliers=10**6)).homography(0, 2) is None
