"""The ``masks`` stage of one episode (App. A.4 arm segmentation): the episode decoded chunk
by chunk, each chunk segmented by the built-in or the plug-in ``masks.segmenter`` names, the
overlaps OR-merged, the A.4 post-processing, the skeleton's envelope; written bit-packed
(:mod:`ego2robot.io.visual`). A.1's mask filter (Path B's hands stage) runs the same
:func:`segment_chunks`."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot import config, plugins
from ego2robot.errors import ConfigError, InputError
from ego2robot.geometry.camera import project
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.progress import progress
from ego2robot.visual.masks.envelope import EnvelopeSettings, allowed
from ego2robot.visual.masks.postprocess import chunk_ranges, postprocess_packed
from ego2robot.visual.masks.settings import (
    BuiltinSegmenterSettings,
    MasksSettings,
    PostprocessSettings,
    masks_settings,
)
from ego2robot.visual.person_prior import synthetic_pixels

log = logging.getLogger(__name__)


def anchor_index(length: int, anchor: str) -> int:
    """The prompt frame of a chunk (A.4: the middle frame)."""
    return {"first": 0, "middle": length // 2, "last": length - 1}[anchor]


def _chunk_segmenter(
    hands: dict[str, dict[str, np.ndarray]],
    K: np.ndarray,
    params: MasksSettings,
    arms: dict[str, np.ndarray] | None = None,
    envelope: EnvelopeSettings | None = None,
):
    """``segment(start, frames) -> (n, H, W) bool`` for the segmenter ``params`` names;
    ``arms`` (side → (T, k, 3) camera-frame arm chain) where the source records the arm."""
    name = params.segmenter
    if name == "builtin":
        from ego2robot.visual.masks.segmenter import segment_arms

        settings = BuiltinSegmenterSettings.from_params(params.settings["builtin"])

        def segment(start: int, frames: np.ndarray) -> np.ndarray:
            end = start + len(frames)
            return segment_arms(
                frames,
                {h: a["keypoints"][start:end] for h, a in hands.items()},
                {h: a["valid"][start:end] for h, a in hands.items()},
                K,
                settings,
                {h: a[start:end] for h, a in (arms or {}).items()},
                envelope,
            )
    else:
        model = plugins.make("ego2robot.segmenters", name, params.settings, "masks.segmenter")

        def segment(start: int, frames: np.ndarray) -> np.ndarray:
            anchor = anchor_index(len(frames), params.anchor)
            if getattr(model, "wants_points", False):  # prompted with the tracked hands too (SAM 3's points mode)
                points = hand_pixels(hands, K, start, start + len(frames))
                return np.asarray(model(frames, params.text_prompt, anchor, points=points), bool)
            return np.asarray(model(frames, params.text_prompt, anchor), bool)

    return segment


def hand_pixels(hands: dict[str, dict[str, np.ndarray]], K: np.ndarray, start: int, end: int) -> dict[str, np.ndarray]:
    """side → (end − start, 21, 2) pixel coordinates of the tracked keypoints of frames
    [start, end), NaN where the hand is not valid or a keypoint lies behind the camera."""
    out = {}
    for side, arrays in hands.items():
        uv = project(arrays["keypoints"][start:end], K)  # NaN behind the camera and for NaN keypoints
        uv[~np.asarray(arrays["valid"][start:end], bool)] = np.nan
        out[side] = uv
    return out


def segment_chunks(
    chunks: Iterable[tuple[int, np.ndarray]],
    num_frames: int,
    hands: dict[str, dict[str, np.ndarray]],
    K: np.ndarray,
    params: MasksSettings | Mapping[str, Any],
    arms: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """Bit-packed person masks ((T, H, ⌈W/8⌉) uint8) of an episode given as its A.4 chunks
    ``(start, frames)``: each chunk segmented, the overlaps OR-merged (an OR of packed bits
    is the OR of the masks), then the A.4 post-processing. Only one chunk's frames and
    masks are unpacked at a time."""
    params = masks_settings(params)
    envelope = EnvelopeSettings.from_params(params.person_envelope)
    postprocess = PostprocessSettings.from_params(params.postprocess)
    segment = _chunk_segmenter(hands, K, params, arms, envelope)
    bits = None
    for start, frames in chunks:
        masks = segment(start, frames)
        if masks.shape != frames.shape[:3]:
            raise ConfigError(
                "masks.segmenter",
                f"{params.segmenter!r} returned masks of shape {masks.shape} for "
                f"{len(frames)} frames of {frames.shape[1:3]}",
            )
        if bits is None:
            bits = np.zeros((num_frames, frames.shape[1], (frames.shape[2] + 7) // 8), np.uint8)
        bits[start : start + len(masks)] |= visual_io.pack(masks)
        width = frames.shape[2]
    if bits is None:
        raise InputError("masks", "no frame to segment")
    bits = postprocess_packed(bits, width, postprocess)
    if envelope.enabled:
        clamp_to_envelope(bits, width, hands, arms or {}, K, envelope)
    return bits


def clamp_to_envelope(
    bits: np.ndarray,
    width: int,
    hands: dict[str, dict[str, np.ndarray]],
    arms: dict[str, np.ndarray],
    K: np.ndarray,
    settings: EnvelopeSettings,
) -> None:
    """The post-processed masks (bit-packed, in place) kept where the skeleton allows the
    person (:mod:`ego2robot.visual.masks.envelope`), frame by frame; a frame with neither a
    hand nor a recorded arm is left as it is."""
    height = bits.shape[1]
    for t in range(len(bits)):
        frame = allowed(
            (height, width),
            [a["keypoints"][t] for a in hands.values() if a["valid"][t]],
            [chain[t] for chain in arms.values()],
            K,
            settings,
        )
        if frame is not None:
            bits[t] &= np.packbits(frame, axis=-1)


def segment_episode(
    frames: np.ndarray,
    hands: dict[str, dict[str, np.ndarray]],
    K: np.ndarray,
    params: MasksSettings | Mapping[str, Any],
) -> np.ndarray:
    """Person masks of every frame of an in-memory video, (T, H, W) bool (see
    :func:`segment_chunks`, which :func:`run_masks` feeds from the decoder instead)."""
    params = masks_settings(params)
    ranges = chunk_ranges(len(frames), params.chunk_frames, params.chunk_overlap_frames)
    chunks = ((start, frames[start:end]) for start, end in ranges)
    return visual_io.unpack(segment_chunks(chunks, len(frames), hands, K, params), frames.shape[2])


def calibrated_hands(
    path: Path,
    hands: dict[str, dict[str, np.ndarray]],
    arms: dict[str, np.ndarray],
    K: np.ndarray,
    params: MasksSettings,
    landmarker: Callable[[], Any] | None,
) -> tuple[dict, dict]:
    """A source's recorded hands (and arms) moved where the picture shows them
    (:mod:`ego2robot.visual.masks.hand_calibration`, ``masks.calibrate_recorded_hands``), from one
    pass over the episode video of the hand landmarker ``landmarker()`` makes (the workflow's
    masks job passes the built-in one with ``hands.settings.builtin``: the masks stage does
    not import the hands package, which imports it)."""
    from ego2robot.visual.masks.hand_calibration import CalibrationSettings, calibrate

    if params.calibrate_recorded_hands is None:
        return hands, arms
    settings = CalibrationSettings.from_params(params.calibrate_recorded_hands)
    if not settings.enabled:
        return hands, arms
    if landmarker is None:
        raise ConfigError(
            "masks.calibrate_recorded_hands", "needs the hand landmarker: pass run_masks(..., landmarker=...)"
        )
    estimator = landmarker()
    try:
        detected = [[d.keypoints_2d for d in estimator(frame) if not d.recovered] for frame in video.iter_frames(path)]
    finally:
        estimator.close()
    hands, arms, share = calibrate(hands, arms, detected, K, settings)
    log.info(
        "recorded hands calibrated to the landmarker: %s of the frames from their own detection",
        ", ".join(f"{side} {value:.0%}" for side, value in sorted(share.items())),
    )
    return hands, arms


def run_masks(
    episode_dir: str | Path,
    out_file: str | Path,
    params: MasksSettings | Mapping[str, Any],
    landmarker: Callable[[], Any] | None = None,
) -> visual_io.PackedMasks:
    """Rule ``masks``: the episode is decoded once, chunk by chunk (A.4's 400-frame chunks);
    a source's recorded hands are first calibrated to the picture with the hand landmarker
    ``landmarker()`` makes (:func:`calibrated_hands`)."""
    params = masks_settings(params)
    episode_dir = Path(episode_dir)
    start = time.perf_counter()
    meta = episode_io.read_meta(episode_dir)
    path = visual_io.episode_video(episode_dir, meta)
    table = tables.read_table(episode_dir / "hands.parquet", tables.HANDS_SCHEMA)
    hands = {h: tables.hand_arrays(table, h, meta.num_frames) for h in meta.hands}
    ranges = chunk_ranges(meta.num_frames, params.chunk_frames, params.chunk_overlap_frames)
    decoded = 0  # frames the chunks reached: a short video cuts the last chunk short

    def chunks():
        nonlocal decoded
        for start, frames in progress(video.iter_chunks(path, ranges), total=len(ranges), desc="masks", unit="chunk"):
            decoded = start + len(frames)
            yield start, frames

    arms = episode_io.read_arm_joints(episode_dir, meta.num_frames)
    if synthetic_pixels(meta.provenance):
        params = masks_settings(config.with_builtin_segmenter(vars(params), person_prior=False))
    elif hands and meta.provenance.get("path") != "B":
        hands, arms = calibrated_hands(path, hands, arms, meta.intrinsics, params, landmarker)
    bits = segment_chunks(chunks(), meta.num_frames, hands, meta.intrinsics, params, arms)
    if decoded != meta.num_frames:
        raise InputError(path, f"decoded {decoded} frames, episode.json says {meta.num_frames}")
    masks = visual_io.PackedMasks(bits, meta.width)
    visual_io.write_mask_bits(out_file, bits, meta.width)
    area = np.bitwise_count(bits.reshape(len(bits), -1)).sum() / max(bits.shape[0] * bits.shape[1] * meta.width, 1)
    log.info(
        "masks: %d frames, mean area %.2f %%, %.2f s/frame",
        len(masks),
        100 * area,
        (time.perf_counter() - start) / max(len(masks), 1),
    )
    return masks
