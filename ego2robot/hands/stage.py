"""Path B's ``hands`` stage (App. A.1): one raw video → an episode-format folder of tracked
hands.

The per-frame estimator, A.1 association (with the mask filter: the visual stage's
segmenter, seeded by a first association), the metric lift, the jump filter and the
temporal optimisation per hand; the camera's motion from the background (or a fixed
camera); written like any episode folder under ``data/hands/{source}/{video}/`` with
``camera_motion`` saying which. A video where no hand is ever found still gets its folder,
with no hands and the reason in ``provenance.no_episode_reason``; the segment step
(:mod:`ego2robot.hands.segmentation`) then makes no episode of it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ego2robot.config import mask_filter_params
from ego2robot.geometry.ego_motion import estimate_camera_motion
from ego2robot.hands import make_estimator
from ego2robot.hands.association import (
    ConfirmSettings,
    JumpFilterSettings,
    NamingSettings,
    associate,
    confirm_recovered,
    jump_filter,
)
from ego2robot.hands.detection import Detection, lift_assigned
from ego2robot.hands.temporal import TemporalSettings, optimise_track
from ego2robot.io import episode as episode_io
from ego2robot.settings import section
from ego2robot.sources import video as video_source
from ego2robot.sources.common import write_episode_folder

log = logging.getLogger(__name__)
SIDES = ("left", "right")


def _first_lift(assigned: list[dict], K: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    hands = {}
    for side in SIDES:
        keypoints = lift_assigned(assigned, side, K)[0]
        valid = np.isfinite(keypoints).all(axis=(1, 2))
        if valid.any():
            hands[side] = {"keypoints": keypoints, "valid": valid}
    return hands


FrameSource = np.ndarray | Callable[[], Iterable[np.ndarray]]


@section("hands.camera_motion")
@dataclass
class CameraMotionSettings:
    """``hands.camera_motion`` (:func:`~ego2robot.geometry.ego_motion.estimate_camera_motion`)."""

    max_rotation_deg_per_s: float


@section("hands")
@dataclass
class HandsSettings:
    """The ``hands`` section of ``params.yaml``, built once per job (:mod:`ego2robot.settings`).
    ``settings`` stays the per-plug-in mapping: the named estimator types its own entry
    (the built-in: :class:`~ego2robot.hands.mediapipe_estimator.MediaPipeSettings`)."""

    estimator: str
    settings: dict[str, Any]
    default_fovy_deg: float
    mask_drop_fraction: float
    mask_filter_max_side_px: int
    camera_motion: CameraMotionSettings
    labels: NamingSettings
    jump_filter: JumpFilterSettings
    temporal: TemporalSettings
    confirm: ConfirmSettings


def hands_settings(params: dict[str, Any] | HandsSettings) -> HandsSettings:
    """``params`` (the ``hands`` section) typed; a typed one as it is."""
    return params if isinstance(params, HandsSettings) else HandsSettings.from_params(params)


def _passes(frames: FrameSource) -> Callable[[], Iterable[np.ndarray]]:
    """A way to go over the frames again and again: an in-memory (T, H, W, 3) array is
    iterated, a function (a decoder) is called for a fresh pass."""
    return frames if callable(frames) else (lambda: iter(frames))


def frame_chunks(frames: Iterable[np.ndarray], ranges: Iterable[tuple[int, int]]) -> Iterator[tuple[int, np.ndarray]]:
    """``(start, frames[start:end])`` for each [start, end) of ``ranges`` (sorted, possibly
    overlapping, like A.4's chunks) from one pass over ``frames``.

    Only the chunk being filled and the one last yielded are held (its overlap with the next
    is copied over): memory follows the chunk length, not the video's."""
    stream = iter(frames)
    next_t = 0  # index of the next frame the stream gives
    held, held_start = None, 0  # the chunk last yielded
    for start, end in ranges:
        if start < held_start:
            raise ValueError(f"ranges must be sorted: {start} after a range starting at {held_start}")
        chunk = None
        if held is not None and start < held_start + len(held):
            overlap = held[start - held_start : end - held_start]
            chunk = np.empty((end - start, *overlap.shape[1:]), overlap.dtype)
            chunk[: len(overlap)] = overlap
        held = None  # the consumer may still hold it; this generator no longer does
        while next_t < end:
            frame = next(stream, None)
            if frame is None:
                raise ValueError(f"the frames end at {next_t}, inside the range [{start}, {end})")
            if next_t >= start:
                if chunk is None:
                    chunk = np.empty((end - start, *frame.shape), frame.dtype)
                chunk[next_t - start] = frame
            next_t += 1
        if chunk is None:
            continue  # an empty range
        held, held_start = chunk, start
        yield start, chunk


def detect_hands(
    frames: Iterable[np.ndarray], params: dict[str, Any] | HandsSettings
) -> tuple[list[list[Detection]], tuple[int, int]]:
    """(the per-frame estimator's detections of every frame, the frames' (width, height);
    (0, 0) without frames), in one pass over ``frames``; ``params``: the ``hands`` section."""
    hands = hands_settings(params)
    estimator = make_estimator({"estimator": hands.estimator, "settings": hands.settings})
    size = (0, 0)
    try:
        detections = []
        for frame in frames:
            size = (frame.shape[1], frame.shape[0])
            detections.append(estimator(frame))
    finally:
        close = getattr(estimator, "close", None)
        if close:
            close()
    return detections, size


def _mask_filter(
    detections: list[list[Detection]],
    assigned: list[dict],
    frames: Callable[[], Iterable[np.ndarray]],
    width: int,
    K: np.ndarray,
    hands: HandsSettings,
    masks_params: dict[str, Any],
) -> list[list[Detection]]:
    """A.1's mask filter: the person masks of the visual stage's segmenter (seeded by the
    first association), chunk by chunk (A.4's ranges) from a fresh pass over the frames and
    kept bit-packed; a detection with more than ``mask_drop_fraction`` of its keypoints
    outside its frame's mask is dropped. The built-in segmenter runs at most
    ``hands.mask_filter_max_side_px`` wide here: the filter only asks which keypoints lie on
    the person, and at the masks stage's working size GrabCut was two thirds of this stage."""
    from ego2robot.hands.association import drop_outside_mask
    from ego2robot.io.visual import PackedMasks
    from ego2robot.visual.masks.postprocess import chunk_ranges
    from ego2robot.visual.masks.stage import segment_chunks

    masks_params = mask_filter_params(masks_params, hands.mask_filter_max_side_px)
    n = len(detections)
    ranges = chunk_ranges(n, masks_params["chunk_frames"], masks_params["chunk_overlap_frames"])
    bits = segment_chunks(frame_chunks(frames(), ranges), n, _first_lift(assigned, K), K, masks_params)
    masks = PackedMasks(bits, width)
    return [drop_outside_mask(d, masks[t], hands.mask_drop_fraction) for t, d in enumerate(detections)]


def tracks_from_detections(
    detections: list[list[Detection]],
    frames: Callable[[], Iterable[np.ndarray]],
    size: tuple[int, int],
    K: np.ndarray,
    params: dict[str, Any] | HandsSettings,
    masks_params: dict[str, Any] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """The tracks of :func:`track_hands` from the detections already made; ``frames`` gives
    a fresh pass over the frames (``size`` = (width, height)) when the mask filter needs one.
    The estimator's second-look detections are confirmed over time first
    (:func:`~ego2robot.hands.association.confirm_recovered`, ``hands.confirm``), and the
    tracks are named left and right from their runs' evidence (``hands.labels``)."""
    hands = hands_settings(params)
    detections = confirm_recovered(detections, hands.confirm)
    assigned = associate(detections, size, hands.labels)
    if masks_params is not None and any(assigned):
        detections = _mask_filter(detections, assigned, frames, size[0], K, hands, masks_params)
        assigned = associate(detections, size, hands.labels)
    out = {}
    for side in SIDES:
        initial, uv, score = lift_assigned(assigned, side, K)
        observed = np.isfinite(initial).all(axis=(1, 2))
        if not observed.any():
            continue
        observed = jump_filter(initial[:, 0], observed, hands.jump_filter)
        initial[~observed] = np.nan
        uv[~observed] = np.nan
        optimised = optimise_track(initial, uv, score, K, hands.temporal)
        optimised[~observed] = np.nan
        out[side] = {
            "keypoints": optimised,
            "keypoints_2d": uv,
            "valid": observed,
            "confidence": np.where(observed, score, 0.0),
        }
    return out


def track_hands(
    frames: FrameSource,
    K: np.ndarray,
    params: dict[str, Any] | HandsSettings,
    masks_params: dict[str, Any] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """Per hand seen: ``keypoints`` (T, 21, 3) camera frame (NaN where not tracked),
    ``keypoints_2d`` (T, 21, 2), ``valid`` (T,), ``confidence`` (T,).

    ``frames``: a (T, H, W, 3) RGB array, or a function returning a fresh iterator over them
    (a decoder: the frames are then never all held). With ``masks_params`` (the ``masks``
    section), A.1's mask filter runs: the person masks of the visual stage's segmenter
    (seeded by a first association) drop the detections with more than
    ``hands.mask_drop_fraction`` of their keypoints outside, then the detections are
    associated again.
    """
    passes = _passes(frames)
    params = hands_settings(params)
    detections, size = detect_hands(passes(), params)
    return tracks_from_detections(detections, passes, size, K, params, masks_params)


def person_masks(
    tracks: dict[str, dict[str, np.ndarray]], size: tuple[int, int], grow_px: int = 25
) -> Callable[[int], np.ndarray]:
    """Rough person masks for the camera-motion step, frame by frame: t → (H, W) bool for
    ``size`` = (H, W): the hulls of frame t's 2D keypoints and each hand's forearm — a band
    as wide as the hand from the wrist to the image border, along the middle knuckle → wrist
    direction — grown by ``grow_px`` (a dilation with a disc of that radius). In a head
    camera the forearms cover much of the lower image and move with the hands; left in, their
    motion read as the camera's (on EgoDex video, centimetres of translation the head never
    made). Nothing is held but the tracks."""
    height, width = size
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow_px + 1, 2 * grow_px + 1))
    reach = float(np.hypot(width, height))

    def mask(t: int) -> np.ndarray:
        canvas = np.zeros((height, width), np.uint8)
        for track in tracks.values():
            if track["valid"][t]:
                uv = track["keypoints_2d"][t]
                hull = cv2.convexHull(np.round(uv).astype(np.int32))
                cv2.fillConvexPoly(canvas, hull, 1)
                direction = uv[0] - uv[9]
                norm = float(np.linalg.norm(direction))
                if norm > 1e-6:
                    end = uv[0] + reach * direction / norm
                    thickness = max(1, int(round(np.ptp(uv, axis=0).max())))
                    cv2.line(
                        canvas, tuple(int(round(v)) for v in uv[0]), tuple(int(round(v)) for v in end), 1, thickness
                    )
        return cv2.dilate(canvas, element) > 0

    return mask


def run_hands(
    source: str,
    video_id: str,
    cfg: dict[str, Any],
    params: dict[str, Any],
    out_dir: str | Path,
    masks_params: dict[str, Any] | None = None,
) -> episode_io.EpisodeMeta:
    """Rule ``hands_video``: the tracked-hands folder of one video.

    The video is never held: it is decoded afresh at the working size for each pass — the
    per-frame estimator, the mask filter's chunks, the camera motion, the episode video —
    so memory follows the longest window a pass keeps (a mask chunk), not the video."""
    hands = hands_settings(params)
    path = video_source.video_file(cfg, video_id)
    stream = video_source.open_video(cfg, path, hands.default_fovy_deg, source)
    (width, height), fps, K = stream.size, stream.fps, stream.K
    detections, _ = detect_hands(stream.frames(), hands)
    n = len(detections)
    tracks = tracks_from_detections(detections, stream.frames, (width, height), K, hands, masks_params) if n else {}
    static = cfg.get("camera_motion", "estimate") == "static"
    wrist = next((t["keypoints"][:, 0] for t in tracks.values()), None)
    T_world_cam = estimate_camera_motion(
        stream.frames(),
        person_masks(tracks, (height, width)),
        K,
        wrist,
        static=static,
        num_frames=n,
        max_step_deg=hands.camera_motion.max_rotation_deg_per_s / fps,
    )
    provenance = {"adapter": "video", "source_file": str(path), "path": "B"}
    if not tracks:
        provenance["no_episode_reason"] = "no hand detected in any frame"
        log.warning("%s: %s", path, provenance["no_episode_reason"])
    meta = episode_io.EpisodeMeta(
        source=source,
        episode=video_id,
        fps=fps,
        width=width,
        height=height,
        num_frames=n,
        instruction=cfg.get("task") or path.stem.replace("_", " "),
        hands=sorted(tracks),
        K=K.tolist(),
        camera_motion="static" if static else "estimated",
        provenance=provenance,
    )
    write_episode_folder(
        out_dir,
        meta,
        stream.frames(),
        T_world_cam,
        {s: t["keypoints"] for s, t in tracks.items()},
        {s: t["valid"] for s, t in tracks.items()},
        {s: t["confidence"] for s, t in tracks.items()},
    )
    log.info("hands %s/%s: %d frames, hands %s, camera %s", source, video_id, n, sorted(tracks), meta.camera_motion)
    return meta
