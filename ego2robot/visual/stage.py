"""The three visual stages of one episode: ``masks``, ``inpaint``, ``depth`` (App. A.4).

Each function reads the episode (and its upstream visual files), runs the built-in or the
plug-in named in ``params.yaml``, and writes one file of :mod:`ego2robot.io.visual`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ego2robot import config, plugins
from ego2robot.errors import ConfigError, InputError
from ego2robot.geometry.camera import project
from ego2robot.geometry.plane import plane_depth
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.progress import progress
from ego2robot.visual import depth as depth_lib
from ego2robot.visual.masks.envelope import EnvelopeSettings, allowed
from ego2robot.visual.masks.postprocess import chunk_ranges, postprocess_packed
from ego2robot.visual.masks.settings import BuiltinSegmenterSettings, PostprocessSettings
from ego2robot.visual.person_prior import synthetic_pixels
from ego2robot.visual.removal.settings import BuiltinInpainterSettings, inpaint_context_frames

if TYPE_CHECKING:
    from ego2robot.visual.removal.spatial import SpatialKey

log = logging.getLogger(__name__)

SENSOR_DEPTH_FILE = "depth.npz"  # in the episode folder when episode.json has_sensor_depth


def anchor_index(length: int, anchor: str) -> int:
    """The prompt frame of a chunk (A.4: the middle frame)."""
    return {"first": 0, "middle": length // 2, "last": length - 1}[anchor]


def _chunk_segmenter(
    hands: dict[str, dict[str, np.ndarray]],
    K: np.ndarray,
    params: dict[str, Any],
    arms: dict[str, np.ndarray] | None = None,
    envelope: EnvelopeSettings | None = None,
):
    """``segment(start, frames) -> (n, H, W) bool`` for the segmenter ``params`` names;
    ``arms`` (side → (T, k, 3) camera-frame arm chain) where the source records the arm."""
    name = params["segmenter"]
    if name == "builtin":
        from ego2robot.visual.masks.segmenter import segment_arms

        settings = BuiltinSegmenterSettings.from_params(params["settings"]["builtin"])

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
        model = plugins.make("ego2robot.segmenters", name, params.get("settings"), "masks.segmenter")

        def segment(start: int, frames: np.ndarray) -> np.ndarray:
            anchor = anchor_index(len(frames), params["anchor"])
            if getattr(model, "wants_points", False):  # prompted with the tracked hands too (SAM 3's points mode)
                points = hand_pixels(hands, K, start, start + len(frames))
                return np.asarray(model(frames, params["text_prompt"], anchor, points=points), bool)
            return np.asarray(model(frames, params["text_prompt"], anchor), bool)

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
    params: dict[str, Any],
    arms: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """Bit-packed person masks ((T, H, ⌈W/8⌉) uint8) of an episode given as its A.4 chunks
    ``(start, frames)``: each chunk segmented, the overlaps OR-merged (an OR of packed bits
    is the OR of the masks), then the A.4 post-processing. Only one chunk's frames and
    masks are unpacked at a time."""
    envelope = EnvelopeSettings.from_params(params["person_envelope"])
    postprocess = PostprocessSettings.from_params(params["postprocess"])
    segment = _chunk_segmenter(hands, K, params, arms, envelope)
    bits = None
    for start, frames in chunks:
        masks = segment(start, frames)
        if masks.shape != frames.shape[:3]:
            raise ConfigError(
                "masks.segmenter",
                f"{params['segmenter']!r} returned masks of shape {masks.shape} for "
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
    frames: np.ndarray, hands: dict[str, dict[str, np.ndarray]], K: np.ndarray, params: dict[str, Any]
) -> np.ndarray:
    """Person masks of every frame of an in-memory video, (T, H, W) bool (see
    :func:`segment_chunks`, which :func:`run_masks` feeds from the decoder instead)."""
    ranges = chunk_ranges(len(frames), params["chunk_frames"], params["chunk_overlap_frames"])
    chunks = ((start, frames[start:end]) for start, end in ranges)
    return visual_io.unpack(segment_chunks(chunks, len(frames), hands, K, params), frames.shape[2])


def _video_matches(episode_dir: Path, meta: episode_io.EpisodeMeta) -> Path:
    path = episode_dir / "rgb.mp4"
    info = video.video_info(path)
    if (info.width, info.height) != (meta.width, meta.height):
        raise InputError(path, f"frames are {info.width}x{info.height}, episode.json says {meta.width}x{meta.height}")
    return path


def _matching_masks(masks_file: str | Path, meta: episode_io.EpisodeMeta) -> visual_io.PackedMasks:
    """The masks file of the episode ``meta`` describes, checked to be one mask per frame at its size."""
    masks = visual_io.open_masks(masks_file)
    if masks.shape != (meta.num_frames, meta.height, meta.width):
        raise InputError(
            masks_file, f"masks {masks.shape} do not match the video ({meta.num_frames}, {meta.height}, {meta.width})"
        )
    return masks


def calibrated_hands(
    path: Path,
    hands: dict[str, dict[str, np.ndarray]],
    arms: dict[str, np.ndarray],
    K: np.ndarray,
    params: dict[str, Any],
    landmarker: Callable[[], Any] | None,
) -> tuple[dict, dict]:
    """A source's recorded hands (and arms) moved where the picture shows them
    (:mod:`ego2robot.visual.masks.hand_calibration`, ``masks.calibrate_recorded_hands``), from one
    pass over the episode video of the hand landmarker ``landmarker()`` makes (the workflow's
    masks job passes the built-in one with ``hands.settings.builtin``: the masks stage does
    not import the hands package, which imports it)."""
    from ego2robot.visual.masks.hand_calibration import CalibrationSettings, calibrate

    settings = CalibrationSettings.from_params(params["calibrate_recorded_hands"])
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
    episode_dir: str | Path, out_file: str | Path, params: dict[str, Any], landmarker: Callable[[], Any] | None = None
) -> visual_io.PackedMasks:
    """Rule ``masks``: the episode is decoded once, chunk by chunk (A.4's 400-frame chunks);
    a source's recorded hands are first calibrated to the picture with the hand landmarker
    ``landmarker()`` makes (:func:`calibrated_hands`)."""
    episode_dir = Path(episode_dir)
    start = time.perf_counter()
    meta = episode_io.read_meta(episode_dir)
    path = _video_matches(episode_dir, meta)
    table = tables.read_table(episode_dir / "hands.parquet", tables.HANDS_SCHEMA)
    hands = {h: tables.hand_arrays(table, h, meta.num_frames) for h in meta.hands}
    ranges = chunk_ranges(meta.num_frames, params["chunk_frames"], params["chunk_overlap_frames"])
    decoded = 0  # frames the chunks reached: a short video cuts the last chunk short

    def chunks():
        nonlocal decoded
        for start, frames in progress(video.iter_chunks(path, ranges), total=len(ranges), desc="masks", unit="chunk"):
            decoded = start + len(frames)
            yield start, frames

    arms = episode_io.read_arm_joints(episode_dir, meta.num_frames)
    if synthetic_pixels(meta.provenance):
        params = config.with_builtin_segmenter(params, person_prior=False)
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


def inpaint_frames(
    frames: np.ndarray,
    masks: np.ndarray,
    params: dict[str, Any],
    targets: range | None = None,
    sources: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(filled frames, fill regions) by the inpainter ``params['method']`` names; only the
    frames in ``targets`` (default all) are filled, the others serve as sources. The
    built-in copies only from the frames ``sources`` allows (default: :func:`person_free`)."""
    from ego2robot.visual.removal.fill import inpaint_video
    from ego2robot.visual.removal.regions import fill_regions, person_free

    name = params["method"]
    if name == "builtin":
        settings = BuiltinInpainterSettings.from_params(params["settings"]["builtin"])
        if sources is None:
            sources = person_free(frames, masks, settings.unmasked_source_max_person)
        result = inpaint_video(frames, masks, settings, targets=targets, sources=sources)
        return result.frames, result.regions
    settings = (params.get("settings") or {}).get(name) or {}
    model = plugins.make("ego2robot.inpainters", name, params.get("settings"), "inpaint.method")
    regions = fill_regions(masks, int(settings.get("mask_dilation", 4)))
    filled = np.asarray(model(frames, regions))
    if filled.shape != frames.shape:
        raise ConfigError("inpaint.method", f"{name!r} returned {filled.shape} for frames {frames.shape}")
    out = frames.copy()
    out[regions] = filled[regions]  # outside the region the source stays bit-identical
    return out, regions


def inpaint_blocks(num_frames: int, block: int, context: int) -> list[tuple[range, tuple[int, int]]]:
    """(targets, [start, end) of the frames they read) per block of ``block`` target frames."""
    out = []
    for a in range(0, num_frames, block):
        b = min(a + block, num_frames)
        out.append((range(a, b), (max(0, a - context), min(num_frames, b + context))))
    return out


def run_inpaint(
    episode_dir: str | Path,
    masks_file: str | Path,
    out_file: str | Path,
    params: dict[str, Any],
    adjacent: dict[str, list[dict[str, str]]] | None = None,
) -> None:
    """Rule ``inpaint``: blocks of ``block_frames`` targets, each with the context frames the
    inpainter reads either side, so memory follows the block, not the episode. For the
    built-in this gives exactly the whole-episode result: a target only reads frames within
    ``max_offset_frames`` of it, and every one of them is in its block's window.

    ``adjacent`` (Path B, ``inpaint.adjacent_episodes``): the episodes cut from the same
    video just before and after this one, nearest first, ``{"before": [{"episode": folder,
    "masks": masks.npz}, ...], "after": [...]}`` (:func:`ego2robot.workflow.adjacent_episodes`).
    Up to the context's frames of them, with their own masks, extend the video either side as
    sources only: the fill reads them as it reads the episode's own frames, and only the
    episode's frames are filled and written."""
    start = time.perf_counter()
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    path = _video_matches(episode_dir, meta)
    masks = _matching_masks(masks_file, meta)
    context = inpaint_context_frames(params)
    # the built-in's settings typed once for the job, passed to every block
    builtin = (
        BuiltinInpainterSettings.from_params(params["settings"]["builtin"]) if params["method"] == "builtin" else None
    )
    before = adjacent_frames(meta, (adjacent or {}).get("before", []), "before", context)
    after = adjacent_frames(meta, (adjacent or {}).get("after", []), "after", context)
    if len(before.frames) or len(after.frames):
        log.info(
            "inpaint: %d frames of the episodes before and %d after are sources too",
            len(before.frames),
            len(after.frames),
        )
    lead, total = len(before.frames), len(before.frames) + meta.num_frames + len(after.frames)
    # Blocks of the episode's own frames, in the coordinates of the extended video.
    blocks = [
        (range(lead + t.start, lead + t.stop), (max(0, lead + t.start - context), min(total, lead + t.stop + context)))
        for t, _ in inpaint_blocks(meta.num_frames, int(params["block_frames"]), context)
    ]
    # Which frames may be copied from, decided once per frame (every frame on rendered pixels,
    # where the prior cannot tell: person_prior.synthetic_pixels).
    free = _SourceFrames(builtin, check_person=not synthetic_pixels(meta.provenance))
    region_bits = np.zeros_like(masks.bits)
    pixels: list[np.ndarray] = []
    own = video.iter_chunks(path, [(max(0, w0 - lead), min(meta.num_frames, w1 - lead)) for _, (w0, w1) in blocks])
    key = None  # the built-in's spatial fill carried on from block to block (frame index in the extended video)
    for (targets, (w0, w1)), (_, own_frames) in progress(
        zip(blocks, own), total=len(blocks), desc="inpaint", unit="block"
    ):
        o0, o1 = max(0, w0 - lead), min(meta.num_frames, w1 - lead)
        if len(own_frames) != o1 - o0:
            raise InputError(path, f"decoded {o0 + len(own_frames)} frames, episode.json says {meta.num_frames}")
        frames = np.concatenate([before.frames[w0:], own_frames, after.frames[: max(0, w1 - lead - meta.num_frames)]])
        window_masks = np.concatenate(
            [before.masks[w0:], masks.frames(o0, o1), after.masks[: max(0, w1 - lead - meta.num_frames)]]
        )
        local = range(targets.start - w0, targets.stop - w0)
        sources = free(w0, frames, window_masks)
        if builtin is not None:
            filled, regions, key = _builtin_block(frames, window_masks, builtin, local, sources, w0, key)
        else:
            filled, regions = inpaint_frames(frames, window_masks, params, targets=local, sources=sources)
        for t in local:
            region_bits[w0 + t - lead] = visual_io.pack(regions[t])
            pixels.append(filled[t][regions[t]])
    visual_io.write_inpainted_parts(out_file, region_bits, pixels, meta.width)
    log.info("inpaint: %.2f s/frame", (time.perf_counter() - start) / max(meta.num_frames, 1))


class AdjacentFrames(NamedTuple):
    """Frames of the adjacent episodes on one side, in video order, with their masks."""

    frames: np.ndarray  # (n, H, W, 3) uint8
    masks: np.ndarray  # (n, H, W) bool


def adjacent_frames(
    meta: episode_io.EpisodeMeta, episodes: list[dict[str, str]], side: str, reach: int
) -> AdjacentFrames:
    """The last (``side="before"``) or first (``"after"``) ``reach`` frames of the episodes
    next to ``meta``'s, nearest first in ``episodes`` (each ``{"episode": folder, "masks":
    masks.npz}``), in video order. An episode is taken only while it is cut from the same
    video at the same size and its frame range meets the last one's; else the side stops
    there (logged). A file that does not match its episode is an :class:`InputError`."""
    if side not in ("before", "after"):
        raise ValueError(f"side must be 'before' or 'after', got {side!r}")
    size = (meta.height, meta.width)
    none = AdjacentFrames(np.zeros((0, *size, 3), np.uint8), np.zeros((0, *size), bool))
    own_range = meta.provenance.get("frame_range")
    if not episodes or reach <= 0 or own_range is None:
        return none
    edge = int(own_range[0] if side == "before" else own_range[1])
    parts: list[AdjacentFrames] = []
    held = 0
    for entry in episodes:
        if held >= reach:
            break
        folder = Path(entry["episode"])
        other = episode_io.read_meta(folder)
        other_range = other.provenance.get("frame_range")
        same = (
            other.provenance.get("source_file") == meta.provenance.get("source_file")
            and (other.height, other.width) == size
            and other_range is not None
        )
        if not same or int(other_range[1] if side == "before" else other_range[0]) != edge:
            log.info("inpaint: %s is not cut next to this episode from the same video; not a source", folder)
            break
        edge = int(other_range[0] if side == "before" else other_range[1])
        take = min(reach - held, other.num_frames)
        first = other.num_frames - take if side == "before" else 0
        other_masks = _matching_masks(entry["masks"], other)
        _, frames = next(video.iter_chunks(_video_matches(folder, other), [(first, first + take)]))
        if len(frames) != take:
            raise InputError(
                folder / "rgb.mp4", f"decoded {first + len(frames)} frames, episode.json says {other.num_frames}"
            )
        parts.append(AdjacentFrames(frames, other_masks.frames(first, first + take)))
        held += take
    if not parts:
        return none
    ordered = parts[::-1] if side == "before" else parts
    return AdjacentFrames(np.concatenate([p.frames for p in ordered]), np.concatenate([p.masks for p in ordered]))


def _builtin_block(
    frames: np.ndarray,
    masks: np.ndarray,
    settings: BuiltinInpainterSettings,
    targets: range,
    sources: np.ndarray,
    start: int,
    key: SpatialKey | None,
) -> tuple[np.ndarray, np.ndarray, SpatialKey | None]:
    """One block of the built-in fill, whose frames start at frame ``start`` of the video
    :func:`run_inpaint` fills (the episode, extended by any adjacent episodes' frames); ``key``
    (indices in that video) is the spatial fill carried in from the block before, and the one to
    carry on is returned (so the blocks give what the whole episode gives)."""
    from ego2robot.visual.removal.fill import inpaint_video

    carried = key._replace(frame=key.frame - start) if key is not None and key.frame >= start else None
    result = inpaint_video(frames, masks, settings, targets=targets, sources=sources, spatial_key=carried)
    out = result.spatial_key
    return result.frames, result.regions, (out._replace(frame=out.frame + start) if out is not None else None)


class _SourceFrames:
    """:func:`~ego2robot.visual.removal.regions.person_free` of the frames of overlapping windows,
    each frame judged once (the person prior runs only on frames with an empty mask), by the
    built-in's ``settings`` (None: a plug-in fills, which takes no sources). Without
    ``check_person`` every frame may be a source."""

    def __init__(self, settings: BuiltinInpainterSettings | None, check_person: bool = True) -> None:
        self.builtin = settings is not None
        self.check_person = check_person
        self.max_person = settings.unmasked_source_max_person if settings is not None else None
        self.known: dict[int, bool] = {}
        self.prior = None

    def __call__(self, start: int, frames: np.ndarray, masks: np.ndarray) -> np.ndarray | None:
        if not self.builtin:
            return None
        if not self.check_person:
            return np.ones(len(frames), bool)
        from ego2robot.visual.removal.regions import person_free

        todo = [t for t in range(len(frames)) if start + t not in self.known]
        if todo:
            if self.prior is None and not masks[todo].reshape(len(todo), -1).any(axis=1).all():
                from ego2robot.visual.person_prior import PersonPrior

                self.prior = PersonPrior()
            for t, ok in zip(todo, person_free(frames[todo], masks[todo], self.max_person, self.prior)):
                self.known[start + t] = bool(ok)
        return np.array([self.known[start + t] for t in range(len(frames))])


def support_plane(gripper_file: str | Path, world_up: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The built-in support plane from the TCP positions at grasp and release events (all
    valid TCP positions when there are fewer than two events); None without any."""
    table = tables.read_table(gripper_file, tables.GRIPPER_SCHEMA)
    points, fallback = [], []
    for hand in sorted(set(table.column("hand").to_pylist())):
        arrays = tables.gripper_arrays(table, hand)
        ok = arrays["valid"] & np.isfinite(arrays["position"]).all(axis=1)
        width = np.where(ok, arrays["width"], np.nan)
        points.append(arrays["position"][depth_lib.grasp_events(width)])
        fallback.append(arrays["position"][ok])
    events = np.concatenate(points) if points else np.empty((0, 3))
    events = events[np.isfinite(events).all(axis=1)]
    if len(events) < 2:
        events = np.concatenate(fallback) if fallback else np.empty((0, 3))
    if len(events) < 2:
        return None
    return depth_lib.fit_support_plane(events, world_up)


def run_depth(
    episode_dir: str | Path,
    gripper_file: str | Path,
    masks_file: str | Path,
    out_file: str | Path,
    params: depth_lib.DepthSettings | dict[str, Any],
) -> visual_io.SceneDepth:
    """Sensor depth when the episode has it (and ``use_sensor_depth``), else the estimator."""
    params = params if isinstance(params, depth_lib.DepthSettings) else depth_lib.DepthSettings.from_params(params)
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    if meta.has_sensor_depth and params.use_sensor_depth:
        sensor = episode_io.read_npz(episode_dir / SENSOR_DEPTH_FILE)
        if "depth" not in sensor or sensor["depth"].shape != (meta.num_frames, meta.height, meta.width):
            raise InputError(
                episode_dir / SENSOR_DEPTH_FILE,
                f"expected depth ({meta.num_frames}, {meta.height}, {meta.width}) in metres",
            )
        result = visual_io.SceneDepth("sensor", depth=np.where(sensor["depth"] > 0, sensor["depth"], np.inf))
        visual_io.write_depth(out_file, result)
        return result
    up = np.asarray(meta.provenance.get("world_up", [0.0, 0.0, 1.0]), float)
    plane = support_plane(gripper_file, up)
    name = params.estimator
    if name == "builtin":
        result = (
            visual_io.SceneDepth("none")
            if plane is None
            else visual_io.SceneDepth("plane", normal=plane[0], offset=plane[1])
        )
        if plane is None:
            log.warning("depth: no valid gripper pose to fit a support plane; nothing will occlude the gripper")
        visual_io.write_depth(out_file, result)
        return result
    model = _depth_model(name, params)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    masks = _matching_masks(masks_file, meta)
    # float16 as stored: a long episode's depth is the largest array this stage holds
    out = np.empty((meta.num_frames, meta.height, meta.width), np.float16)
    for t, frame in enumerate(video.iter_frames(episode_dir / "rgb.mp4")):
        estimate = np.asarray(model(frame), np.float32)
        if getattr(model, "relative", True):
            if plane is None:
                raise InputError(
                    gripper_file,
                    "a relative depth model needs a support plane to scale it, and no gripper pose is valid",
                )
            reference = plane_depth(plane[0], plane[1], meta.intrinsics, T_world_cam[t], meta.width, meta.height)
            if getattr(model, "disparity", False):
                estimate = depth_lib.align_disparity_to_plane(estimate, reference, masks[t])
            else:
                estimate = depth_lib.scale_to_plane(estimate, reference, masks[t])
        out[t] = estimate
    result = visual_io.SceneDepth("model", depth=out)
    visual_io.write_depth(out_file, result)
    return result


def _depth_model(name: str, params: depth_lib.DepthSettings) -> depth_lib.DepthModel:
    settings = params.settings.get(name) or {}
    if name == "torchscript":
        if "path" not in settings:
            raise ConfigError("depth.settings.torchscript.path", "the TorchScript depth model needs a local file path")
        return depth_lib.TorchScriptDepth(settings["path"])
    return plugins.make("ego2robot.depth_models", name, params.settings, "depth.estimator")
