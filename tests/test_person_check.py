"""The L1 check ``person_visible`` (issue 20): the person prior on a composite frame, outside
the drawn robot. Real pixels from ../shared/data/human_hand_video.mp4 (a static webcam, a
bare right hand and forearm in front of a grey wall); the margin logic on plain arrays."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from ego2robot.config import load_params
from ego2robot.curation import l1
from ego2robot.curation.person_check import PersonCheck, grow, margin_px, person_fraction, skipped
from ego2robot.io import video
from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior
from tests.helpers import SHARED_DATA

PARAMS = load_params()["curation"]
VIDEO = SHARED_DATA / "human_hand_video.mp4"
ROBOT_GREY = (150, 150, 155)


def test_robot_pixels_and_their_margin_do_not_count():
    probability = np.zeros((100, 200), np.float32)
    probability[40:60, 50:70] = 0.9  # 400 person pixels
    robot = np.zeros((100, 200), bool)
    assert person_fraction(probability, None, 0.5, 3) == pytest.approx(400 / 20000)
    assert person_fraction(probability, robot, 0.5, 3) == pytest.approx(400 / 20000)
    robot[40:60, 50:67] = True  # the robot covers all but a 3-px strip: the margin takes it
    assert person_fraction(probability, robot, 0.5, 0) == pytest.approx(60 / 20000)
    assert person_fraction(probability, robot, 0.5, 3) == 0.0
    assert person_fraction(probability, robot, 0.95, 0) == 0.0  # below the probability threshold
    assert margin_px((360, 640), 0.02) == 7 and margin_px((120, 160), 0.02) == 2
    assert grow(np.zeros((5, 5), bool), 2).sum() == 0


def test_a_skipped_source_is_not_measured():
    params = PARAMS["person_visible"]
    assert skipped(params, "synthetic", {}) and not skipped(params, "my_videos", {"adapter": "video"})
    assert skipped(
        params, "mine", {"adapter": "folder", "seed": 3, "kind": "right", "index": 0}
    )  # a copied synthetic episode
    with PersonCheck(params, skip=True) as check:
        assert check.prior is None and np.isnan(check(np.zeros((8, 8, 3), np.uint8), None))
    assert not _invalid(float("nan"))


def _invalid(fraction: float) -> bool:
    n = 20
    facts = {
        "frame": np.arange(n),
        "visible_pixels": np.full(n, 500),
        "robot_mask_fraction": np.full(n, 0.1),
        "self_contacts": np.zeros(n, int),
        "cross_arm_contacts": np.zeros(n, int),
        "detected_right": np.ones(n, bool),
        "interpolated_right": np.zeros(n, bool),
        "tracking_error_right_m": np.full(n, 0.01),
        "person_fraction": np.full(n, fraction),
    }
    flags = l1.l1_flags(facts, ["right"], 30.0, PARAMS["l1"])
    return bool(flags.reasons[l1.PERSON_VISIBLE].all())


@pytest.mark.skipif(not VIDEO.is_file(), reason=f"real test recording not found at {VIDEO}")
def test_a_visible_real_hand_is_flagged_and_a_removed_or_covered_one_is_not():
    frames = [cv2.resize(f, (640, 360), interpolation=cv2.INTER_AREA) for f in video.iter_frames_at(VIDEO, [30, 150])]
    robot = np.zeros((360, 640), bool)
    robot[120:330, 30:170] = True  # a robot drawn left of the hand, on the wall
    with PersonCheck(PARAMS["person_visible"]) as check, PersonPrior(MASKS_MODEL) as prior:
        for frame in frames:
            seen = frame.copy()
            seen[robot] = ROBOT_GREY
            assert _invalid(check(seen, robot)), "the hand is in plain view beside the robot"
            # Removed: a generous region around what the prior sees (P > 0.1, grown 10 px)
            # filled from its surroundings. The fill region comes from the prior itself, so
            # this says the rest of the frame (wall, cup, robot, the shirt's remains) stays
            # under the threshold once the person is gone.
            region = grow(prior(frame) > 0.1, 10)
            removed = cv2.inpaint(frame, region.astype(np.uint8), 5, cv2.INPAINT_TELEA)
            removed[robot] = ROBOT_GREY
            assert not _invalid(check(removed, robot))
            # Covered: the robot drawn over the person (what the render stage aims for).
            covered = frame.copy()
            covered[region] = ROBOT_GREY
            assert not _invalid(check(covered, region))
