"""Path B's ``segment`` checkpoint and ``episode_from_segment`` (App. A.2): a tracked video's
folder (``data/hands/{source}/{video}/``, :mod:`ego2robot.hands.stage`) → subtask episodes.

With a VLM endpoint (``segment.method: vlm`` and ``vlm.endpoint`` set), the A.2 prompt per
60-second clip; otherwise the built-in cut between grasp–release cycles of the hand
trajectories, every piece with the source's task text as its instruction. Each subtask is
then cut out of the tracked folder as an episode folder of its own.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.action import retarget
from ego2robot.action.trajectory import grasp_settings, keypoints_to_world
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io.atomic import write_text_atomic
from ego2robot.settings import section
from ego2robot.sources.common import write_episode_folder
from ego2robot.visual.depth import grasp_events
from ego2robot.vlm.client import VLMSettings

log = logging.getLogger(__name__)


@section("segment")
@dataclass
class SegmentSettings:
    """The ``segment`` section of ``params.yaml`` (:func:`run_segment`)."""

    method: str  # vlm | presplit
    presplit_s: float
    min_subtask_s: float
    prompt: str


def grasp_cycles(folder: str | Path, grasp: dict[str, float]) -> list[tuple[int, int]]:
    """[start, end) frames of the built-in segmentation: the video cut halfway between each
    release and the next grasp of any hand (one piece without such a pair). ``grasp``: the
    gripper width's settings (:func:`ego2robot.action.trajectory.grasp_settings`)."""
    folder = Path(folder)
    meta = episode_io.read_meta(folder)
    T_world_cam = tables.camera_poses(tables.read_table(folder / "camera.parquet", tables.CAMERA_SCHEMA))
    table = tables.read_table(folder / "hands.parquet", tables.HANDS_SCHEMA)
    events: list[tuple[int, str]] = []
    for side in meta.hands:
        arrays = tables.hand_arrays(table, side, meta.num_frames)
        ok = arrays["valid"]
        world = np.where(ok[:, None, None], keypoints_to_world(arrays["keypoints"], T_world_cam), np.nan)
        width = np.where(ok, retarget.grasp_frames(np.nan_to_num(world), side, **grasp).width, np.nan)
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


def merge_short_pieces(pieces: list[tuple[int, int]], min_frames: int) -> list[tuple[int, int]]:
    """Consecutive [start, end) pieces with each one shorter than ``min_frames`` joined to
    its shorter neighbour (the previous one at the end, the next at the start), so that a
    track found in runs of a few frames, whose grasp signal flickers, gives a few episodes
    rather than many tiny ones dropped; a video shorter than ``min_frames`` gives none."""
    pieces = [tuple(p) for p in pieces if p[1] > p[0]]
    while len(pieces) > 1:
        k = min(range(len(pieces)), key=lambda i: pieces[i][1] - pieces[i][0])
        if pieces[k][1] - pieces[k][0] >= min_frames:
            break
        if k == 0:
            j = 1
        elif k == len(pieces) - 1:
            j = k - 1
        else:
            j = k - 1 if pieces[k - 1][1] - pieces[k - 1][0] <= pieces[k + 1][1] - pieces[k + 1][0] else k + 1
        a, b = min(k, j), max(k, j)
        pieces[a : b + 1] = [(pieces[a][0], pieces[b][1])]
    return [p for p in pieces if p[1] - p[0] >= min_frames]


def run_segment(
    folder: str | Path, out_file: str | Path, segment: dict[str, Any], vlm: dict[str, Any], grasp: dict[str, Any]
) -> list[dict[str, Any]]:
    """Checkpoint ``segment_video``: ``segments.json`` = [{episode, start_frame, end_frame,
    instruction}] for one tracked video ([] with a reason when it has no hand). ``grasp``:
    the keys of the ``action`` section the gripper width reads (``config.grasp_params``)."""
    folder = Path(folder)
    segment_settings, vlm_settings = SegmentSettings.from_params(segment), VLMSettings.from_params(vlm)
    meta = episode_io.read_meta(folder)
    result: dict[str, Any] = {"video": meta.episode, "segments": []}
    if not meta.hands or meta.num_frames == 0:
        result["reason"] = meta.provenance.get("no_episode_reason", "no hand tracked")
    elif segment_settings.method == "vlm" and vlm_settings.endpoint:
        result["segments"] = _vlm_segments(folder, meta, segment_settings, vlm_settings)
        result["method"] = "vlm"
    else:
        min_frames = max(1, int(round(segment_settings.min_subtask_s * meta.fps)))
        pieces = merge_short_pieces(grasp_cycles(folder, grasp_settings(grasp)), min_frames)
        result["segments"] = [{"start_frame": a, "end_frame": b, "instruction": meta.instruction} for a, b in pieces]
        result["method"] = "grasp_cycles"
    for k, seg in enumerate(result["segments"]):
        seg["episode"] = f"{meta.episode}-{k:03d}"
    write_text_atomic(out_file, json.dumps(result, indent=1) + "\n")
    return result["segments"]


def _frames_at(path: Path, indices: list[int]) -> Iterator[np.ndarray]:
    """The frame at each of ``indices`` (non-decreasing, repeats allowed), in that order,
    from one decode that holds only the frame last given."""
    wanted = sorted(set(indices))
    decoded = zip(wanted, video.iter_frames_at(path, wanted))
    at, frame = -1, None
    for t in indices:
        if t < at:
            raise ValueError(f"frame indices must not decrease: {t} after {at}")
        while at < t:
            item = next(decoded, None)
            if item is None:
                from ego2robot.errors import InputError

                raise InputError(path, f"video has no frame {t}")
            at, frame = item
        yield frame


def _vlm_segments(
    folder: Path, meta: episode_io.EpisodeMeta, segment: SegmentSettings, settings: VLMSettings
) -> list[dict[str, Any]]:
    from ego2robot.vlm.client import ChatClient, downscale, fill_prompt
    from ego2robot.vlm.subtasks import merge_clips, presplit, subtasks_from_answer

    client = ChatClient(settings)
    duration = meta.num_frames / meta.fps
    split = presplit(duration, segment.presplit_s)
    # the sampled frame of each pick (sample_fps per second of every clip), decoded once
    picks = [
        [min(int(s * meta.fps), meta.num_frames - 1) for s in np.arange(start, end, 1.0 / settings.sample_fps)]
        for start, end in split
    ]
    sampled = _frames_at(folder / "rgb.mp4", [t for clip in picks for t in clip])
    clips = []
    for (start, end), indices in zip(split, picks):
        length = end - start
        images = [downscale(next(sampled), settings.max_image_side_px) for _ in indices]
        prompt = fill_prompt(segment.prompt, duration=f"{length:.1f}", task_desc=meta.instruction)
        clips.append(
            (
                start,
                client.ask(prompt, images, lambda text, d=length: subtasks_from_answer(text, d, segment.min_subtask_s)),
            )
        )
    out = []
    for task in merge_clips(clips, segment.min_subtask_s):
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
            keypoints[side], valid[side], confidence[side] = (
                arrays["keypoints"][a:b],
                arrays["valid"][a:b],
                arrays["confidence"][a:b],
            )
    frames = (f for k, f in enumerate(video.iter_frames(folder / "rgb.mp4")) if a <= k < b)
    out_meta = replace(
        meta,
        episode=episode,
        num_frames=b - a,
        instruction=seg["instruction"],
        hands=sorted(keypoints),
        provenance={**meta.provenance, "video": meta.episode, "frame_range": [a, b]},
    )
    write_episode_folder(out_dir, out_meta, frames, T_world_cam, keypoints, valid, confidence)
    log.info("episode %s: frames [%d, %d) of %s, %s", episode, a, b, meta.episode, asdict(out_meta)["hands"])
