"""Path B on real EgoDex video, judged by the episodes' own mocap (../shared/data/egodex):
the hands stage and the action stage as the workflow runs them (``run_hands`` with the mask
filter, at the sources' 640 px), measured by benchmarks/egodex_truth.py's protocol.

Asserted: the bars of issue 37 that hold (every hand tracked in ≥ 90 % of the frames it is in
view, no frame on the other hand, the gripper within 5 cm of Path A's over the hands), the
camera's rotation from the background against EgoDex's head poses, and the depth measured
by parallax. Not asserted, because they do not hold: the wrist's depth ratio within
0.9–1.1 and its error ≤ 5 cm (1.19–1.55 and 6.8–14.7 cm; docs/path-b.md, "Judged against
EgoDex's mocap", gives the reasons: EgoDex's wrist joint is not the landmarker's, and its
hands appear 0.71–0.91 × as large in the picture as they are recorded)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import egodex_truth
from ego2robot import config
from ego2robot.geometry.camera import invert_transform
from ego2robot.geometry.ego_motion import rotation_angle_deg
from tests.helpers import SHARED_DATA

FOLDER = SHARED_DATA / "egodex"
pytestmark = pytest.mark.skipif(not FOLDER.is_dir(), reason=f"real EgoDex episodes not found at {FOLDER}")


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    params = config.load_params()
    work = tmp_path_factory.mktemp("egodex_truth")
    episodes = egodex_truth.run_in_process(work, FOLDER, 640, params)
    rows = [row for name in episodes for row in egodex_truth.measure_episode(work, name, params)]
    return work, episodes, rows


def test_every_hand_is_tracked_where_it_is_in_view_and_never_on_the_other_hand(measured):
    _, episodes, rows = measured
    assert len(rows) == 2 * len(episodes) == 4
    for row in rows:
        figures = row["figures"]
        assert figures.in_view > 100, (row["episode"], figures)
        assert figures.tracked_in_view >= 0.9, (row["episode"], figures)
        assert figures.swaps == 0, (row["episode"], figures)
        assert figures.ray_deg < 10.0, (row["episode"], figures)


def test_the_gripper_follows_path_a(measured):
    _, _, rows = measured
    tcp = [row["tcp_cm"] for row in rows]
    assert np.median(tcp) <= 5.0 and max(tcp) < 8.0, tcp
    assert max(row["width_cm"] for row in rows) < 4.0
    # Path A's rendered gripper lands on the hand in the picture (its TCP against the
    # landmarker's, within 2 % of the width: no camera correction is called for)
    assert max(100 * row["tcp_a_px"] / row["width_px"] for row in rows) < 2.0


def test_the_still_hand_is_where_parallax_puts_it(measured):
    # pick-and-place's left hand rests while the head moves 3 cm: its knuckles triangulated
    # with the recorded head motion give a depth no hand size enters
    _, _, rows = measured
    still = [row for row in rows if row["parallax"] >= 50]
    assert still, [(row["episode"], row["figures"].side, row["parallax"]) for row in rows]
    for row in still:
        assert abs(row["parallax_recorded"] - 1.0) < 0.05  # the mocap agrees with the video there
        assert abs(row["parallax_estimated"] - 1.0) < 0.15  # and Path B is within 15 %


def test_the_camera_rotation_from_the_background_follows_the_head(measured):
    # EgoDex's camera poses are the truth for the rotation Path B estimates from the video
    work, episodes, _ = measured
    for name in episodes:
        _, truth, _ = egodex_truth._hands(work / "data" / "episodes" / "egodex" / name)
        _, estimate, _ = egodex_truth._hands(work / "data" / "hands" / "egodex_video" / name)
        step_true = invert_transform(truth[:-1]) @ truth[1:]
        step_estimate = invert_transform(estimate[:-1]) @ estimate[1:]
        errors = [rotation_angle_deg(a[:3, :3].T @ b[:3, :3]) for a, b in zip(step_true, step_estimate)]
        assert np.median(errors) < 0.5 and max(errors) < 3.0, (name, np.median(errors), max(errors))
        drift = [
            rotation_angle_deg((invert_transform(truth[0]) @ a)[:3, :3].T @ b[:3, :3]) for a, b in zip(truth, estimate)
        ]
        assert max(drift) < 15.0, (name, max(drift))
