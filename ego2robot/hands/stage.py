"""Path B stages: ``hands`` (one raw video → an episode-format folder of tracked hands) and
``segment`` (that folder → subtask episodes), App. A.1–A.2.

``hands``: the per-frame estimator, A.1 association (with the mask filter: the visual
stage's segmenter, seeded by a first association), the metric lift, the jump filter and the
temporal optimisation per hand; the camera's motion from the background (or a fixed
camera); written like any episode folder under ``data/hands/{source}/{video}/`` with
``camera_motion`` saying which. A video where no hand is ever found still gets its folder,
with no hands and the reason in ``provenance.no_episode_reason``; ``segment`` then makes no
episode of it.

``segment``: with a VLM endpoint (``segment.method: vlm`` and ``vlm.endpoint`` set), the
A.2 prompt per 60-second clip; otherwise the built-in cut between grasp–release cycles of
the hand trajectories, every piece with the source's task text as its instruction.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ego2robot.action import retarget
from ego2robot.action.trajectory import keypoints_to_world
from ego2robot.geometry.ego_motion import estimate_camera_motion
from ego2robot.hands import make_estimator
from ego2robot.hands.association import associate, jump_filter
from ego2robot.hands.detection import lift_assigned
from ego2robot.hands.temporal import TemporalSettings, optimise_track
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io.atomic import write_text_atomic
from ego2robot.sources import video as video_source
from ego2robot.sources.common import write_episode_folder
from ego2robot.visual.depth import grasp_events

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


def track_hands(frames: np.ndarray, K: np.ndarray, params: dict[str, Any],
                masks_params: dict[str, Any] | None = None) -> dict[str, dict[str, np.ndarray]]:  # fmt: skip
    """Per hand seen: ``keypoints`` (T, 21, 3) camera frame (NaN where not tracked),
    ``keypoints_2d`` (T, 21, 2), ``valid`` (T,), ``confidence`` (T,).

    With ``masks_params`` (the ``masks`` section), A.1's mask filter runs: the person masks
    of the visual stage's segmenter (seeded by a first association) drop the detections
    with more than ``hands.mask_drop_fraction`` of their keypoints outside, then the
    detections are associated again.
    """
    estimator = make_estimator(params)
    try:
        detections = [estimator(frame) for frame in frames]
    finally:
        close = getattr(estimator, "close", None)
        if close:
            close()
    assigned = associate(detections)
    if masks_params is not None and any(assigned):
        from ego2robot.hands.association import drop_outside_mask
        from ego2robot.visual.stage import segment_episode

        masks = segment_episode(frames, _first_lift(assigned, K), K, masks_params)
        detections = [drop_outside_mask(d, masks[t], params["mask_drop_fraction"]) for t, d in enumerate(detections)]
        assigned = associate(detections)
    out = {}
    settings = TemporalSettings.from_params(params["temporal"])
    for side in SIDES:
        initial, uv, score = lift_assigned(assigned, side, K)
        observed = np.isfinite(initial).all(axis=(1, 2))
        if not observed.any():
            continue
        observed = jump_filter(initial[:, 0], observed, params["jump_filter"]["median_factor"],
                               params["jump_filter"]["floor_m_per_frame"])  # fmt: skip
        initial[~observed] = np.nan
        uv[~observed] = np.nan
        optimised = optimise_track(initial, uv, score, K, settings)
        optimised[~observed] = np.nan
        out[side] = {"keypoints": optimised, "keypoints_2d": uv, "valid": observed, "confidence": np.where(observed, score, 0.0)}
    return out


def person_masks(tracks: dict[str, dict[str, np.ndarray]], shape: tuple[int, int, int], grow_px: int = 25) -> np.ndarray:
    """Rough person masks for the camera-motion step: the hulls of the 2D keypoints grown
    by ``grow_px`` (the forearm is not in them; the mask margin of the tracker covers it)."""
    n, height, width = shape
    masks = np.zeros((n, height, width), np.uint8)
    for track in tracks.values():
        for t in np.flatnonzero(track["valid"]):
            hull = cv2.convexHull(np.round(track["keypoints_2d"][t]).astype(np.int32))
            cv2.fillConvexPoly(masks[t], hull, 1)
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow_px + 1, 2 * grow_px + 1))
    return np.stack([cv2.dilate(m, element) > 0 for m in masks]) if n else masks.astype(bool)


def run_hands(source: str, video_id: str, cfg: dict[str, Any], params: dict[str, Any], out_dir: str | Path,
              masks_params: dict[str, Any] | None = None) -> episode_io.EpisodeMeta:  # fmt: skip
    """Rule ``hands_video``: the tracked-hands folder of one video."""
    path = video_source.video_file(cfg, video_id)
    frames, fps, K = video_source.read_video(cfg, path, params["default_fovy_deg"])
    n, height, width = frames.shape[:3]
    tracks = track_hands(frames, K, params, masks_params) if n else {}
    static = cfg.get("camera_motion", "estimate") == "static"
    wrist = next((t["keypoints"][:, 0] for t in tracks.values()), None)
    T_world_cam = estimate_camera_motion(frames, person_masks(tracks, (n, height, width)), K, wrist, static=static)
    provenance = {"adapter": "video", "source_file": str(path), "path": "B"}
    if not tracks:
        provenance["no_episode_reason"] = "no hand detected in any frame"
        log.warning("%s: %s", path, provenance["no_episode_reason"])
    meta = episode_io.EpisodeMeta(
        source=source, episode=video_id, fps=fps, width=width, height=height, num_frames=n,
        instruction=cfg.get("task") or path.stem.replace("_", " "), hands=sorted(tracks), K=K.tolist(),
        camera_motion="static" if static else "estimated", provenance=provenance,
    )  # fmt: skip
    write_episode_folder(out_dir, meta, iter(frames), T_world_cam, {s: t["keypoints"] for s, t in tracks.items()},
                         {s: t["valid"] for s, t in tracks.items()}, {s: t["confidence"] for s, t in tracks.items()})  # fmt: skip
    log.info("hands %s/%s: %d frames, hands %s, camera %s", source, video_id, n, sorted(tracks), meta.camera_motion)
    return meta


def grasp_cycles(folder: str | Path) -> list[tuple[int, int]]:
    """[start, end) frames of the built-in segmentation: the video cut halfway between each
    release and the next grasp of any hand (one piece without such a pair)."""
    folder = Path(folder)
    meta = episode_io.read_meta(folder)
    T_world_cam = tables.camera_poses(tables.read_table(folder / "camera.parquet", tables.CAMERA_SCHEMA))
    table = tables.read_table(folder / "hands.parquet", tables.HANDS_SCHEMA)
    events: list[tuple[int, str]] = []
    for side in meta.hands:
        arrays = tables.hand_arrays(table, side, meta.num_frames)
        ok = arrays["valid"]
        world = np.where(ok[:, None, None], keypoints_to_world(arrays["keypoints"], T_world_cam), np.nan)
        width = np.where(ok, retarget.grasp_frames(np.nan_to_num(world), side).width, np.nan)
        mid = 0.5 * (np.nanmin(width) + np.nanmax(width)) if np.isfinite(width).any() else np.nan
        for frame in grasp_events(width):
            closing = np.isfinite(width[frame]) and width[frame] < mid
            events.append((int(frame), "grasp" if closing else "release"))
    events.sort()
    cuts = [0]
    for (f0, kind0), (f1, kind1) in zip(events, events[1:]):
        if kind0 == "release" and kind1 == "grasp":
            cuts.append((f0 + f1) // 2)
    cuts.append(meta.num_frames)
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if b > a]


def run_segment(folder: str | Path, out_file: str | Path, segment: dict[str, Any], vlm: dict[str, Any]) -> list[dict[str, Any]]:
    """Checkpoint ``segment_video``: ``segments.json`` = [{episode, start_frame, end_frame,
    instruction}] for one tracked video ([] with a reason when it has no hand)."""
    folder = Path(folder)
    meta = episode_io.read_meta(folder)
    result: dict[str, Any] = {"video": meta.episode, "segments": []}
    if not meta.hands or meta.num_frames == 0:
        result["reason"] = meta.provenance.get("no_episode_reason", "no hand tracked")
    elif segment["method"] == "vlm" and vlm.get("endpoint"):
        result["segments"] = _vlm_segments(folder, meta, segment, vlm)
        result["method"] = "vlm"
    else:
        min_frames = max(1, int(round(segment["min_subtask_s"] * meta.fps)))
        pieces = [(a, b) for a, b in grasp_cycles(folder) if b - a >= min_frames]
        result["segments"] = [{"start_frame": a, "end_frame": b, "instruction": meta.instruction} for a, b in pieces]
        result["method"] = "grasp_cycles"
    for k, seg in enumerate(result["segments"]):
        seg["episode"] = f"{meta.episode}-{k:03d}"
    write_text_atomic(out_file, json.dumps(result, indent=1) + "\n")
    return result["segments"]


def _vlm_segments(folder: Path, meta: episode_io.EpisodeMeta, segment: dict[str, Any], vlm: dict[str, Any]) -> list[dict[str, Any]]:
    from ego2robot.vlm.client import ChatClient, VLMSettings, downscale, fill_prompt
    from ego2robot.vlm.subtasks import merge_clips, presplit, subtasks_from_answer

    client = ChatClient(VLMSettings.from_params(vlm))
    frames = video.read_frames(folder / "rgb.mp4")
    duration = meta.num_frames / meta.fps
    clips = []
    for start, end in presplit(duration, segment["presplit_s"]):
        length = end - start
        picks = np.arange(start, end, 1.0 / float(vlm["sample_fps"]))
        images = [downscale(frames[min(int(s * meta.fps), meta.num_frames - 1)], int(vlm["max_image_side_px"])) for s in picks]
        prompt = fill_prompt(segment["prompt"], duration=f"{length:.1f}", task_desc=meta.instruction)
        clips.append((start, client.ask(prompt, images, lambda text, d=length: subtasks_from_answer(text, d, segment["min_subtask_s"]))))
    out = []
    for task in merge_clips(clips, segment["min_subtask_s"]):
        a, b = int(round(task.start_s * meta.fps)), min(meta.num_frames, int(round(task.end_s * meta.fps)))
        if b > a:
            out.append({"start_frame": a, "end_frame": b, "instruction": task.description})
    return out


def cut_episode(folder: str | Path, segments_file: str | Path, episode: str, out_dir: str | Path) -> None:
    """Rule ``episode_from_segment``: one subtask of a tracked video as an episode folder."""
    folder = Path(folder)
    segments = json.loads(Path(segments_file).read_text())["segments"]
    seg = next((s for s in segments if s["episode"] == episode), None)
    if seg is None:
        from ego2robot.errors import InputError

        raise InputError(segments_file, f"no segment named {episode}")
    a, b = seg["start_frame"], seg["end_frame"]
    meta = episode_io.read_meta(folder)
    T_world_cam = tables.camera_poses(tables.read_table(folder / "camera.parquet", tables.CAMERA_SCHEMA))[a:b]
    table = tables.read_table(folder / "hands.parquet", tables.HANDS_SCHEMA)
    keypoints, valid, confidence = {}, {}, {}
    for side in meta.hands:
        arrays = tables.hand_arrays(table, side, meta.num_frames)
        if arrays["valid"][a:b].any():
            keypoints[side], valid[side], confidence[side] = arrays["keypoints"][a:b], arrays["valid"][a:b], arrays["confidence"][a:b]
    frames = (f for k, f in enumerate(video.iter_frames(folder / "rgb.mp4")) if a <= k < b)
    out_meta = replace(meta, episode=episode, num_frames=b - a, instruction=seg["instruction"], hands=sorted(keypoints),
                       provenance={**meta.provenance, "video": meta.episode, "frame_range": [a, b]})  # fmt: skip
    write_episode_folder(out_dir, out_meta, frames, T_world_cam, keypoints, valid, confidence)
    log.info("episode %s: frames [%d, %d) of %s, %s", episode, a, b, meta.episode, asdict(out_meta)["hands"])
