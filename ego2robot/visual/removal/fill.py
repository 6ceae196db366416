"""Hand removal: fill the person's pixels with the background other frames saw (App. A.4).

The built-in is a temporally consistent video inpainter for a moving head camera:

1. The fill region of frame t is the arm mask dilated by ``mask_dilation_px`` (the masks'
   edges blend skin into background; ProPainter dilates for the same reason).
2. For source frames s at growing temporal distance (every one of the ``near_sources``
   nearest, then the rest of ``max_sources`` spread geometrically to ``max_offset_frames``),
   the image motion s → t is a homography fitted (RANSAC) to Lucas–Kanade tracks of corners
   outside both fill regions (:mod:`ego2robot.visual.homography`). A source that cannot see
   any still-open pixel by the chained frame-to-frame motion is not fitted at all.
   A homography is exact for a rotating camera and close for the small head translations
   of egocentric video relative to a tabletop at arm's length.
3. Frame s, warped into t, contributes wherever its own pixels are more than
   ``source_margin_px`` from its arm mask. That margin is smaller than the fill region's
   growth: the fill region must swallow the mask's blended edge in t, but in s only the
   edge itself is spoilt, and a narrower margin lets more of the background be copied. Where
   a mask misses the arm's rim, that rim is copied back; a wider margin keeps it out
   (EgoDex pick-and-place: 10 px left 7.4 % of the recorded arm's samples arm-coloured
   against 10.8 % at 2) but leaves more to the spatial fill (the kitchen clip's person ratio
   0.424 → 0.490; docs/visual.md).
   A warped source whose band around the region still differs from the target's by more
   than ``max_context_error`` (mean absolute, after the flow and gain refinement) is
   misregistered and not copied from: it would paste a shifted scene.
   Every fill pixel takes the per-channel median of the first ``samples_per_pixel`` frames
   that saw its background (nearest in time first), so codec noise and small registration
   errors average out and neighbouring frames get the same fill (no flicker).
4. Only pixels that no frame saw (the person covered them the whole episode) are filled
   spatially: by ``cv2.inpaint`` (Telea, ``spatial_method: telea``, shipped), which
   diffuses the boundary's colours inward, or by PatchMatch (``patchmatch``, the
   PyPatchMatch package), which copies patches of the surrounding scene. On egocentric
   footage the arm stays in the lower part of the view, so half the fill region or more
   can be such pixels (kitchen clip: 45–72 % per episode), and Telea's smooth fill of a
   long region reads as a blurred arm (docs/visual.md). A fill synthesised that way is carried into the next targets
   (``spatial_carry``): the frame where it was made is a key, warped into each later target
   by their homography for the pixels that target's sources also never saw, so the
   synthesised scene moves with the camera instead of being drawn anew in every frame
   (PatchMatch's per-frame choice of patches flickers); only what the key does not cover is
   synthesised again, and a target where most of it is becomes the next key. PatchMatch
   and the carry are not shipped: on the real kitchen clip they raised the person
   segmenter's residual and copied the dark shirt into the fill (docs/visual.md).

Pixels outside the fill region are copied, so they stay bit-identical to the source.
:class:`VideoInpainter` is the plug-in protocol (ProPainter implements it on a GPU with the
App. A.4 settings in ``params.yaml``); :func:`~ego2robot.visual.removal.spatial.inpaint_spatial` is the single-frame baseline
the benchmark compares against.
"""

from __future__ import annotations

import logging
from typing import Any, NamedTuple, Protocol

import cv2
import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.visual.homography import FrameTracker
from ego2robot.visual.removal.regions import fill_regions
from ego2robot.visual.removal.registration import (
    context_error,
    context_ring,
    crop_box,
    refine_source,
    tracker_settings,
    warp_free,
    warp_source,
)
from ego2robot.visual.removal.settings import BuiltinInpainterSettings, builtin_inpainter_settings
from ego2robot.visual.removal.spatial import SpatialKey, carry_spatial_fill, fill_unseen

log = logging.getLogger(__name__)


REFINE_MIN_PX = 64  # a source that would fill fewer open pixels is used as the homography warps it (cost)


class VideoInpainter(Protocol):
    """An inpainting plug-in: frames (T, H, W, 3) uint8 and fill regions (T, H, W) bool →
    frames with the regions filled; pixels outside the regions must be returned unchanged."""

    def __call__(self, frames: np.ndarray, regions: np.ndarray) -> np.ndarray: ...


def _source_order(t: int, num_frames: int, s: BuiltinInpainterSettings) -> list[int]:
    """Source frames for target ``t``: nearest first, alternating sides, within the limits."""
    order = []
    for offset in range(s.min_offset_frames, s.max_offset_frames + 1):
        for source in (t - offset, t + offset):
            if 0 <= source < num_frames:
                order.append(source)
    if len(order) <= s.max_sources:
        return order
    # Every near frame (the least parallax and lighting change, so the best registered),
    # then the rest of the budget spread geometrically over the range: far frames are
    # where the arm has moved away from pixels it covers for long.
    n = min(s.near_sources, s.max_sources)
    near, rest = order[:n], order[n:]
    if n == s.max_sources:
        return near
    picks = np.unique(np.round(np.geomspace(1, len(rest), s.max_sources - len(near))).astype(int) - 1)
    return near + [rest[i] for i in picks]


class InpaintResult(NamedTuple):
    frames: np.ndarray  # (T, H, W, 3) uint8, the filled video
    regions: np.ndarray  # (T, H, W) bool, the pixels that were filled
    unseen: np.ndarray  # (T, H, W) bool, filled spatially: no frame saw their background
    source_offset: np.ndarray | None = (
        None  # (T, H, W) int16 with trace=True: |s − t| of the nearest source s that filled the pixel, 0 if none
    )
    spatial_key: SpatialKey | None = None  # the key frame after the last target (pass it on to fill the next targets)


def inpaint_video(
    frames: np.ndarray,
    masks: np.ndarray,
    settings: BuiltinInpainterSettings | dict[str, Any],
    targets: range | None = None,
    sources: np.ndarray | None = None,
    trace: bool = False,
    spatial_key: SpatialKey | None = None,
) -> InpaintResult:
    """Built-in inpainter (see the module docstring).

    ``frames`` (T, H, W, 3) uint8, ``masks`` (T, H, W) bool arm masks. Outside the returned
    regions the output equals the input bit for bit. Only the frames in ``targets`` (default
    all) are filled; the others are sources only (the stage fills an episode block by block).
    ``sources`` (T,) bool: the frames whose background may be copied (default all). A frame
    whose mask is empty because the segmenter had nothing to go on is not known to be free
    of the person; copying from it would paste the arm back (a ghost), so the stage leaves
    such frames out (:func:`~ego2robot.visual.removal.regions.person_free`).

    ``trace``: also return, per fill pixel, how far in time its nearest source was
    (``source_offset``; for benchmarks: what the fill's error is made of).
    ``spatial_key``: the key frame whose spatial fill is carried into the first targets
    (step 4), as an earlier call over earlier targets returned it (index in these frames), so
    that filling an episode block by block gives what filling it whole does.
    """
    s = builtin_inpainter_settings(settings)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ShapeError("frames", "(T, H, W, 3) uint8", frames.shape)
    if masks.shape != frames.shape[:3]:
        raise ShapeError("masks", str(frames.shape[:3]), masks.shape)
    regions = fill_regions(masks, s.mask_dilation_px)
    occluded = fill_regions(masks, s.source_margin_px)
    num_frames, height, width = regions.shape
    gray = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames])
    registration = FrameTracker(gray, regions, tracker_settings(s))
    out = frames.copy()
    never = np.zeros_like(regions)
    offsets = np.zeros(regions.shape, np.int16) if trace else None
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST) if s.flow_refine else None
    key = spatial_key  # the frame whose spatial fill is carried (step 4)
    for t in range(num_frames) if targets is None else targets:
        target = regions[t]
        if not target.any():
            continue
        ys, xs = np.nonzero(target)
        box = crop_box(ys, xs, s.context_px, height, width)
        y0, x0 = box[0], box[2]
        py, px = ys - y0, xs - x0
        crop_target = target[box[0] : box[1], box[2] : box[3]]
        target_crop = frames[t][box[0] : box[1], box[2] : box[3]]
        ring = context_ring(crop_target, s.context_px)
        samples = np.zeros((s.samples_per_pixel, len(ys), 3), np.uint8)
        count = np.zeros(len(ys), np.int32)
        for source in _source_order(t, num_frames, s):
            if sources is not None and not sources[source]:
                continue
            guess = registration.chained(source, t)
            if not warp_free(~occluded[source], guess, box)[py, px][count < s.samples_per_pixel].any():
                continue  # by the chained frame-to-frame motion, this source sees none of the open pixels: not worth a fit
            H = registration.fit(source, t, guess)  # = registration.homography(source, t), the chain computed once
            if H is None:
                continue
            warped, seen = warp_source(frames[source], ~occluded[source], H, box)
            opens = int((seen[py, px] > 0)[count < s.samples_per_pixel].sum())
            if not opens:
                continue  # this source sees none of the pixels still open
            if (s.flow_refine or s.gain_compensation) and opens >= REFINE_MIN_PX:
                warped, seen = refine_source(target_crop, crop_target, warped, seen, s, dis, ring)
            if (
                s.max_context_error > 0
                and context_error(target_crop, warped, (seen > 0) & ring & ~crop_target) > s.max_context_error
            ):
                continue  # misregistered (a wrong homography, parallax the flow did not follow): it would paste a shifted scene
            # Shrink what counts as seen by a pixel: bilinear samples at its edge mix in
            # the arm and the black outside the image.
            seen = cv2.erode(seen, np.ones((3, 3), np.uint8))[py, px] > 0
            take = seen & (count < s.samples_per_pixel)
            samples[count[take], np.flatnonzero(take)] = warped[py[take], px[take]]
            if offsets is not None:
                first = take & (count == 0)
                offsets[t, ys[first], xs[first]] = abs(source - t)
            count[take] += 1
            if (count >= s.samples_per_pixel).all():
                break
        filled = np.zeros((len(ys), 3), np.uint8)
        for k in range(1, s.samples_per_pixel + 1):
            rows = count == k
            if rows.any():
                filled[rows] = np.median(samples[:k, rows].astype(np.float32), axis=0).round().astype(np.uint8)
        out[t, ys, xs] = filled
        unseen = np.zeros_like(target)
        unseen[ys[count == 0], xs[count == 0]] = True
        never[t] = unseen
        if unseen.any():
            left = unseen
            if s.spatial_carry and key is not None and abs(t - key.frame) <= s.max_offset_frames:
                left = carry_spatial_fill(out, key, t, unseen, registration, box)
            if left.any():
                out[t][left] = fill_unseen(out[t], left, target, s)[left]
            if s.spatial_carry and left.sum() > 0.5 * unseen.sum():
                key = SpatialKey(
                    t, out[t].copy(), unseen
                )  # most of this spatial fill is new: later targets carry it from here
    filled_px = int(regions.sum()) if targets is None else int(regions[targets.start : targets.stop].sum())
    log.debug(
        "inpaint: %d fill pixels, %.1f %% filled spatially (never seen)",
        filled_px,
        100.0 * never.sum() / max(filled_px, 1),
    )
    return InpaintResult(out, regions, never, offsets, key)
