"""The landmarker's joints of each recorded hand: the workflow's hand estimator on an episode
video, its detections given to the recorded (ground-truth) hands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ego2robot.geometry.camera import project
from ego2robot.io import episode as episode_io
from ego2robot.io import video


def landmarker_joints(
    meta: episode_io.EpisodeMeta, folder: Path, truth: dict[str, np.ndarray], params: dict
) -> dict[str, np.ndarray]:
    """Per recorded side, (T, 21, 2) the landmarker's joints of that hand (NaN where none):
    the workflow's estimator (``params``: the ``hands`` section) on ``folder/rgb.mp4``, each
    confident (not recovered) detection given to the recorded hand (``truth``: per side
    (T, 21, 3) camera-frame joints, NaN where not recorded) whose projected joints lie
    nearest by median pixel distance, the nearest detection winning where two claim one hand."""
    from ego2robot.hands.stage import detect_hands

    detections, _ = detect_hands(video.iter_frames(folder / "rgb.mp4"), params)
    K = np.asarray(meta.K)
    out = {side: np.full((meta.num_frames, 21, 2), np.nan) for side in truth}
    for t, frame in enumerate(detections):
        nearest: dict[str, float] = {}
        for det in frame:
            if det.recovered:
                continue
            distance = {
                side: float(np.median(np.linalg.norm(project(truth[side][t], K) - det.keypoints_2d, axis=1)))
                for side in truth
                if np.isfinite(truth[side][t]).all() and (truth[side][t][:, 2] > 0).all()
            }
            if distance:
                side = min(distance, key=distance.get)
                if distance[side] < nearest.get(side, np.inf):
                    nearest[side] = distance[side]
                    out[side][t] = det.keypoints_2d
    return out
