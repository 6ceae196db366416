"""Path B building blocks (App. A.1): metric lift of 2D keypoints, mask filter,
left/right association undoing label swaps, the jump filter — on the synthetic source
with its 3D keypoints withheld (projected to 2D with 3 px noise, 10 % of frames dropped)."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot import config
from ego2robot.geometry.camera import project
from ego2robot.hands.association import JumpFilterSettings, NamingSettings, associate, drop_outside_mask, jump_filter
from ego2robot.hands.detection import Detection, lift_assigned, lift_to_camera
from tests.conftest import GT_CONFIG
from tests.helpers import generated_episode
from tests.shipped_settings import shipped_settings


def test_lift_recovers_the_translation_exactly_without_noise():
    rng = np.random.default_rng(0)
    shape = rng.normal(0, 0.04, (21, 3))
    shape -= shape[0]
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    truth = shape + np.array([0.05, -0.03, 0.45])
    lifted = lift_to_camera(shape, project(truth, K), K)
    assert np.abs(lifted - truth).max() < 1e-6


@pytest.fixture(scope="module")
def bimanual():

    return generated_episode(GT_CONFIG, "bimanual-000")


def _detections(ep, noise_px=3.0, drop=0.1, swaps=(10, 40, 70), seed=0):
    """What a detector would report: noisy 2D, the metric shape (wrist-relative), a label
    that is wrong on a few frames, some frames missed."""
    rng = np.random.default_rng(seed)
    K = ep.meta.intrinsics
    frames = []
    for t in range(ep.meta.num_frames):
        dets = []
        if rng.uniform() >= drop:
            for side in ep.meta.hands:
                kp = ep.keypoints_cam[side][t]
                uv = project(kp, K) + rng.normal(0, noise_px, (21, 2))
                label = ("left" if side == "right" else "right") if t in swaps else side
                dets.append(Detection(uv, label, float(rng.uniform(0.7, 1.0)), kp - kp[0]))
        frames.append(dets)
    return frames


def test_association_undoes_swaps_and_the_per_frame_lift_is_close(bimanual):
    ep = bimanual
    K = ep.meta.intrinsics
    tracks = associate(_detections(ep), None, shipped_settings(NamingSettings))
    errors, wrong = [], 0
    for t, assigned in enumerate(tracks):
        for side, det in assigned.items():
            kp = lift_to_camera(det.shape_m, det.keypoints_2d, K)
            truth = ep.keypoints_cam[side][t]
            errors.append(np.linalg.norm(kp[0] - truth[0]))
            wrong += int(np.linalg.norm(det.keypoints_2d[0] - project(truth[0], K)) > 20)
    assert wrong == 0  # every swapped label was undone
    # Per frame, 3 px of noise on a ~50 px hand moves the depth by centimetres; the 2 cm
    # of the acceptance is for the tracks after temporal optimisation.
    assert np.median(errors) < 0.035


def test_mask_filter_drops_detections_outside_the_person(bimanual):
    ep = bimanual
    t = 40
    dets = _detections(ep, drop=0.0)[t]
    mask = ep.rendered.arm_mask[t]
    drop = config.load_params()["hands"]["mask_drop_fraction"]
    assert len(drop_outside_mask(dets, mask, drop)) == 2
    far = Detection(dets[0].keypoints_2d + np.array([0.0, -200.0]), "left", 0.99, dets[0].shape_m)
    assert len(drop_outside_mask([*dets, far], mask, drop)) == 2


def test_jump_filter_removes_frames_faster_than_the_threshold():
    wrist = np.zeros((30, 3))
    wrist[:, 0] = np.linspace(0, 0.029, 30)  # 1 mm per frame
    wrist[12] += [0.0, 0.05, 0.0]  # one wrong detection 5 cm away
    valid = jump_filter(wrist, np.ones(30, bool), shipped_settings(JumpFilterSettings))
    # the step into the outlier and the step back both exceed max(4 × 1 mm, 3 mm)
    assert not valid[12] and not valid[13] and valid[[11, 14]].all() and valid.sum() == 28


def test_temporal_optimisation_brings_the_wrists_within_2_cm(bimanual):
    from ego2robot.hands.temporal import TemporalSettings, optimise_track

    ep = bimanual
    K = ep.meta.intrinsics
    tracks = associate(_detections(ep), None, shipped_settings(NamingSettings))
    for side in ep.meta.hands:
        initial, uv, conf = lift_assigned(tracks, side, K)
        optimised = optimise_track(initial, uv, conf, K, shipped_settings(TemporalSettings, depth_range_m=[0.05, 0.9]))
        truth = ep.keypoints_cam[side]
        before = np.nanmedian(np.linalg.norm(initial[:, 0] - truth[:, 0], axis=1))
        after = np.median(np.linalg.norm(optimised[:, 0] - truth[:, 0], axis=1))  # gaps included
        assert after < 0.02 and after < before
        lengths = np.linalg.norm(optimised[:, 9] - optimised[:, 0], axis=1)  # wrist → middle MCP
        assert lengths.std() / lengths.mean() < 0.05


def test_estimator_selection():
    from ego2robot import config
    from ego2robot.errors import ConfigError
    from ego2robot.hands import make_estimator

    hands = config.load_params()["hands"]
    with pytest.raises(ConfigError, match="hands.estimator.*no_such_estimator"):
        make_estimator({**hands, "estimator": "no_such_estimator"})
    estimator = make_estimator(hands)
    assert estimator(np.zeros((120, 160, 3), np.uint8)) == []  # nothing in a black frame
    estimator.close()


class ProjectedGroundTruth:
    """A test estimator plug-in: the synthetic GT keypoints projected with 3 px noise, 10 %
    of frames missed, labels swapped on a few frames (frames are identified by order)."""

    episode = None

    def __init__(self, settings: dict) -> None:
        self.frames = iter(_detections(ProjectedGroundTruth.episode))

    def __call__(self, rgb: np.ndarray) -> list[Detection]:
        return next(self.frames)


def test_estimator_protocol_feeds_path_b_tracking(bimanual, monkeypatch):
    from importlib.metadata import EntryPoint

    from ego2robot import config, plugins
    from ego2robot.hands.stage import track_hands

    real = plugins.entry_points

    def entry_points(group=None):  # noqa: ANN001
        found = list(real(group=group))
        if group == "ego2robot.hand_estimators":
            found.append(EntryPoint("gtproj", "tests.test_hands_association:ProjectedGroundTruth", group))
        return found

    monkeypatch.setattr(plugins, "entry_points", entry_points)
    ProjectedGroundTruth.episode = bimanual
    params = {**config.load_params()["hands"], "estimator": "gtproj"}
    tracks = track_hands(bimanual.rendered.rgb, bimanual.meta.intrinsics, params)
    assert sorted(tracks) == ["left", "right"]
    for side, track in tracks.items():
        ok = track["valid"]
        error = np.linalg.norm(track["keypoints"][ok, 0] - bimanual.keypoints_cam[side][ok, 0], axis=1)
        assert ok.mean() > 0.8 and np.median(error) < 0.02


# Naming the two tracks left and right (ego2robot.hands.association.name_runs), on scripted
# detections in a 640 × 360 head-camera image: each hand a fan of keypoints about its middle
# knuckle, its forearm (middle knuckle → wrist, continued) leaving the image on its own side.
SIZE = (640, 360)


def _hand(centre, side: str, label: str, score: float = 0.9) -> Detection:
    centre = np.asarray(centre, float)
    forearm = np.array([-0.6, 1.0]) if side == "left" else np.array([0.6, 1.0])
    forearm /= np.linalg.norm(forearm)
    uv = np.array(
        [
            centre + 12.0 * np.array([np.cos(a), np.sin(a)]) * (1 + k % 4)
            for k, a in enumerate(np.linspace(-2.8, -0.3, 21))
        ]
    )
    uv[9] = centre
    uv[0] = centre + 45.0 * forearm  # the wrist, towards the forearm
    return Detection(uv, label, score, np.zeros((21, 3)))


def _named(frames, **settings):
    return associate(frames, SIZE, shipped_settings(NamingSettings, **settings))


def test_labels_wrong_all_video_long_are_undone_by_the_forearms_side():
    frames = [
        [_hand((220 + t, 200), "left", "right", 0.7), _hand((420 - t, 200), "right", "left", 0.7)] for t in range(40)
    ]
    for frame in _named(frames):
        assert frame["left"].keypoints_2d[0, 0] < frame["left"].keypoints_2d[9, 0]  # its forearm goes left
        assert frame["right"].keypoints_2d[0, 0] > frame["right"].keypoints_2d[9, 0]
    # without the forearm's side only the (wrong) labels are left, and they win
    for frame in _named(frames, forearm_weight=0.0):
        assert frame["left"].keypoints_2d[0, 0] > frame["left"].keypoints_2d[9, 0]


def test_a_swap_where_the_hands_cross_is_undone():
    # The hands pass each other: nearest-wrist continuity alone hands each track to the other
    # hand at the crossing; the runs after it are named by their own evidence.
    frames = []
    for t in range(60):
        x_left, x_right = 200 + 4 * t, 440 - 4 * t
        frames.append([_hand((x_left, 200 + (t % 2)), "left", "left"), _hand((x_right, 200), "right", "right")])
    for t, frame in enumerate(_named(frames)):
        assert set(frame) == {"left", "right"}
        assert frame["left"].keypoints_2d[9, 0] == pytest.approx(200 + 4 * t), t
    # and a track whose labels flip for a stretch (the estimator unsure) keeps its name
    for frame in frames[20:30]:
        frame[0].label, frame[1].label = "right", "left"
    for t, frame in enumerate(_named(frames)):
        assert frame["left"].keypoints_2d[9, 0] == pytest.approx(200 + 4 * t), t


def test_a_hand_that_leaves_and_comes_back_on_the_other_side_is_renamed():
    # The right hand only, lost for 20 frames; what comes back is the left hand, far from
    # where the right one was last: a new run, named by its own labels and forearm.
    frames = [[_hand((450, 200), "right", "right")] for _ in range(20)] + [[] for _ in range(20)]
    frames += [[_hand((180, 210), "left", "left")] for _ in range(20)]
    named = _named(frames)
    assert all(set(f) == {"right"} for f in named[:20]) and all(set(f) == {"left"} for f in named[40:])
