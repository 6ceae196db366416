"""The ``inpaint`` stage of one episode (App. A.4 hand removal): the fill regions (the arm
masks grown) filled by the built-in (:mod:`ego2robot.visual.removal.fill`) or the plug-in
``inpaint.method`` names, block by block so memory follows the block, not the episode;
written as the filled pixels only (:mod:`ego2robot.io.visual`)."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ego2robot import plugins
from ego2robot.errors import ConfigError, InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import video
from ego2robot.io import visual as visual_io
from ego2robot.progress import progress
from ego2robot.visual.person_prior import synthetic_pixels
from ego2robot.visual.removal.settings import (
    BuiltinInpainterSettings,
    InpaintSettings,
    inpaint_context_frames,
    inpaint_settings,
)

if TYPE_CHECKING:
    from ego2robot.visual.removal.spatial import SpatialKey

log = logging.getLogger(__name__)


def inpaint_frames(
    frames: np.ndarray,
    masks: np.ndarray,
    params: InpaintSettings | Mapping[str, Any],
    targets: range | None = None,
    sources: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(filled frames, fill regions) by the inpainter ``params.method`` names; only the
    frames in ``targets`` (default all) are filled, the others serve as sources. The
    built-in copies only from the frames ``sources`` allows (default: :func:`person_free`)."""
    from ego2robot.visual.removal.fill import inpaint_video
    from ego2robot.visual.removal.regions import fill_regions, person_free

    params = inpaint_settings(params)
    name = params.method
    if name == "builtin":
        settings = BuiltinInpainterSettings.from_params(params.settings["builtin"])
        if sources is None:
            sources = person_free(frames, masks, settings.unmasked_source_max_person)
        result = inpaint_video(frames, masks, settings, targets=targets, sources=sources)
        return result.frames, result.regions
    dilation = int(params.plugin_setting("mask_dilation"))
    model = plugins.make("ego2robot.inpainters", name, params.settings, "inpaint.method")
    regions = fill_regions(masks, dilation)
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
    params: InpaintSettings | Mapping[str, Any],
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
    params = inpaint_settings(params)
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    path = visual_io.episode_video(episode_dir, meta)
    masks = visual_io.episode_masks(masks_file, meta)
    context = inpaint_context_frames(params)
    # the built-in's settings typed once for the job, passed to every block
    builtin = BuiltinInpainterSettings.from_params(params.settings["builtin"]) if params.method == "builtin" else None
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
        for t, _ in inpaint_blocks(meta.num_frames, params.block_frames, context)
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
        other_masks = visual_io.episode_masks(entry["masks"], other)
        _, frames = next(video.iter_chunks(visual_io.episode_video(folder, other), [(first, first + take)]))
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
                from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior

                self.prior = PersonPrior(MASKS_MODEL)
            for t, ok in zip(todo, person_free(frames[todo], masks[todo], self.max_person, self.prior)):
                self.known[start + t] = bool(ok)
        return np.array([self.known[start + t] for t in range(len(frames))])
