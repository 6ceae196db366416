"""The completion protocol on real frames: arm-shaped masks pasted over a real clip, so that
the background under them is known and a fill can be compared with it.

This is the standard video-inpainting protocol (real frames, the mask pasted on): a window of
frames from the middle of a clip at the workflow's working size (:func:`window`), the
ground-truth arm masks of a synthetic episode (:func:`arm_shapes`) scaled uniformly to the
frame's height and placed bottom-centred (:func:`fitted_shape`), moved along a smooth random
path (:func:`pasted_masks`), so that the background under a mask shows in other frames as it
does behind a real moving arm. The comparison leaves out the pixels the person segmenter
calls person in the real frame (:func:`person_masks`): there the "known background" is the
real arm, which a fill should not reproduce.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import cv2
import numpy as np

from ego2robot.io import video

MIN_COMPARED_PX = 50  # frames with fewer compared pixels are left out of a per-frame figure
VIDEO_SOURCE = "my_videos"  # the video source params.yaml ships (adapter: video)


def window(clip: Path, length: int, params: dict, source: str = VIDEO_SOURCE) -> np.ndarray:
    """(length, H, W, 3) frames from the middle of ``clip`` at the working size of ``params``'
    video source ``source`` (its ``max_side_px``); the last ``length`` decoded when the
    container's header overstates the clip's length."""
    from ego2robot.sources.video import open_video

    cfg = {**params["sources"][source], "max_duration_s": None}
    stream = open_video(cfg, clip, params["hands"]["default_fovy_deg"])
    start = max(0, video.video_info(clip).num_frames // 2 - length // 2)
    kept: deque[np.ndarray] = deque(maxlen=length)
    for t, frame in enumerate(stream.frames()):
        kept.append(frame)
        if t + 1 >= start + length:
            break
    return np.stack(kept)


def arm_shapes(episode: str, params: dict) -> np.ndarray:
    """(T, h, w) bool ground-truth arm masks of synthetic ``episode`` as ``params``' synthetic
    source generates it (its frames with an arm)."""
    from ego2robot.sources import synthetic

    masks = synthetic.generate(params["sources"]["synthetic"], "synthetic", episode).rendered.arm_mask
    return masks[masks.reshape(len(masks), -1).any(axis=1)]


def smooth_path(length: int, rng: np.random.Generator) -> np.ndarray:
    """(length, 2) offsets in [−1, 1], each axis a normalised sum of three sinusoids of
    0.5–2 cycles over the window with random phases and weights."""
    t = np.arange(length)[:, None] / max(length, 1)
    path = np.zeros((length, 2))
    for axis in range(2):
        cycles, phases, weights = rng.uniform(0.5, 2.0, 3), rng.uniform(0, 2 * np.pi, 3), rng.uniform(0.3, 1.0, 3)
        path[:, axis] = (weights * np.sin(2 * np.pi * cycles * t + phases)).sum(axis=1) / weights.sum()
    return path


def fitted_shape(shape: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A (h, w) mask scaled uniformly to the frame's height (or width, whichever fits) and
    placed bottom-centred in a frame of ``size`` = (W, H), as uint8 0/1, so that an arm
    entering from the bottom still does."""
    width, height = size
    scale = min(width / shape.shape[1], height / shape.shape[0])
    w, h = round(shape.shape[1] * scale), round(shape.shape[0] * scale)
    out = np.zeros((height, width), np.uint8)
    x0 = (width - w) // 2
    out[height - h :, x0 : x0 + w] = cv2.resize(shape.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    return out


def pasted_masks(shapes: np.ndarray, size: tuple[int, int], length: int, seed: int, amplitude: float) -> np.ndarray:
    """(length, H, W) bool: the shapes (played forward and back) fitted to ``size`` =
    (width, height) and shifted along a smooth random path seeded by ``seed``: sideways by
    up to ``amplitude`` of the width either way, down by up to ``amplitude`` of the height
    (never up, so that an arm entering from the bottom edge stays attached to it)."""
    width, height = size
    order = np.arange(length) % max(2 * len(shapes) - 2, 1)
    order = np.where(order < len(shapes), order, 2 * len(shapes) - 2 - order)
    path = smooth_path(length, np.random.default_rng(seed))
    dx, dy = amplitude * width * path[:, 0], amplitude * height * (path[:, 1] + 1) / 2
    out = np.zeros((length, height, width), bool)
    for t, s in enumerate(order):
        shift = np.float32([[1, 0, dx[t]], [0, 1, dy[t]]])
        out[t] = cv2.warpAffine(fitted_shape(shapes[s], size), shift, (width, height), flags=cv2.INTER_NEAREST) > 0
    return out


def person_masks(frames: np.ndarray) -> np.ndarray:
    """(T, H, W) bool: the pixels MediaPipe's person segmenter calls person in each frame
    (:func:`ego2robot.visual.person_prior.person_pixels`), one segmenter for the clip."""
    from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior, person_pixels

    with PersonPrior(MASKS_MODEL) as prior:
        return np.stack([person_pixels(prior(f)) for f in frames])
