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
App. A.4 settings in ``params.yaml``); :func:`inpaint_spatial` is the single-frame baseline
the benchmark compares against.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple, Protocol

import cv2
import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.visual.homography import FrameTracker, TrackerSettings

log = logging.getLogger(__name__)
SPATIAL_METHODS = ("patchmatch", "telea")
REFINE_MIN_PX = 64  # a source that would fill fewer open pixels is used as the homography warps it (cost)
FLOW_MIN_PX = 0.5  # flow refinement is skipped where the median flow around the region is below this (registered)


@dataclass(frozen=True)
class BuiltinInpainterSettings:
    """Knobs of the built-in inpainter (``inpaint.settings.builtin`` in ``params.yaml``)."""

    mask_dilation_px: int = 4  # fill-region growth around the arm mask (px)
    max_offset_frames: int = 90  # farthest source frame considered, either side
    max_sources: int = 48  # source frames warped per target frame at most
    near_sources: int = 16  # of which the nearest in time, all of them; the rest spread geometrically over the range
    samples_per_pixel: int = 3  # frames whose background is median-combined per pixel
    source_margin_px: int = 2  # a source pixel this close to its own frame's arm mask is not used
    min_offset_frames: int = 2  # nearer frames mostly show the arm where it is now
    max_corners: int = 400  # corners tracked per frame pair
    corner_margin_px: int = 6  # corners this close to a fill region are skipped (occluder edges move with it)
    ransac_px: float = 1.5  # RANSAC reprojection threshold of the homography (px)
    ransac_max_iters: int = 300  # RANSAC iterations at most per homography (OpenCV's 2000 took 40 % of the fill's time, for the same fill)
    max_context_error: float = 14.0  # a warped source whose band around the region differs from the target's by more (mean |Δ|, grey levels) is misregistered: not copied
    min_inliers: int = 25  # homographies with fewer inlier tracks are not trusted
    spatial_method: str = "telea"  # never-seen pixels: "telea" (cv2.inpaint) or "patchmatch" (scene texture; docs/visual.md)
    spatial_radius_px: int = 5  # cv2.inpaint neighbourhood for never-seen pixels (telea)
    patch_radius_px: int = 3  # PatchMatch patch radius: (2r + 1)² pixels compared (patchmatch)
    patch_context_px: int = 48  # PatchMatch copies from the scene this far around the never-seen pixels (patchmatch)
    spatial_carry: bool = False  # a spatial fill is carried into later targets from its key frame (module docstring, step 4)
    spatial_guard_px: int = 4  # pixels this close outside the region are not spatial context (a missed arm edge)
    spatial_seam_px: int = 4  # copied pixels this close to the unseen ones are not spatial context (a source's arm edge)
    flow_refine: bool = True  # align each warped source to the target by DIS optical flow (parallax the homography leaves)
    gain_compensation: bool = True  # match each warped source's colour to the target's around the region (exposure, speculars)
    context_px: int = 24  # the band around the region that registration refinement and gain read
    unmasked_source_max_person: float = 0.002  # a frame without a mask is a source only if the person prior finds less of the frame than this

    @classmethod
    def from_dict(cls, settings: dict[str, Any] | None, key: str = "inpaint.settings.builtin") -> BuiltinInpainterSettings:
        """Defaults overridden by ``settings``; an unknown name raises :class:`ConfigError`."""
        known = {f.name for f in fields(cls)}
        for name in settings or {}:
            if name not in known:
                raise ConfigError(f"{key}.{name}", f"unknown setting (known: {sorted(known)})")
        out = replace(cls(), **(settings or {}))
        if out.spatial_method not in SPATIAL_METHODS:
            raise ConfigError(f"{key}.spatial_method", f"expected one of {list(SPATIAL_METHODS)}, got {out.spatial_method!r}")
        return out


class VideoInpainter(Protocol):
    """An inpainting plug-in: frames (T, H, W, 3) uint8 and fill regions (T, H, W) bool →
    frames with the regions filled; pixels outside the regions must be returned unchanged."""

    def __call__(self, frames: np.ndarray, regions: np.ndarray) -> np.ndarray: ...


def fill_regions(masks: np.ndarray, dilation_px: int) -> np.ndarray:
    """(T, H, W) arm masks grown by ``dilation_px`` with an elliptical element."""
    masks = np.asarray(masks, bool)
    if masks.ndim != 3:
        raise ShapeError("masks", "(T, H, W)", masks.shape)
    if dilation_px <= 0:
        return masks.copy()
    size = 2 * dilation_px + 1
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return np.stack([cv2.dilate(m.astype(np.uint8), element) > 0 for m in masks])


def inpaint_spatial(frame: np.ndarray, region: np.ndarray, radius: int = 5) -> np.ndarray:
    """Single-frame baseline: ``cv2.inpaint`` (Telea) over ``region``; other pixels copied."""
    if not region.any():
        return frame.copy()
    filled = cv2.inpaint(frame, region.astype(np.uint8), radius, cv2.INPAINT_TELEA)
    out = frame.copy()
    out[region] = filled[region]
    return out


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


def _tracker_settings(s: BuiltinInpainterSettings) -> TrackerSettings:
    """The registration of step 2: corners away from the source's fill region, tracks
    not ending in the target's, and a homography only where ``min_inliers`` tracks agree."""
    return TrackerSettings(
        max_corners=s.max_corners,
        exclude_margin_px=s.corner_margin_px,
        ransac_px=s.ransac_px,
        ransac_max_iters=s.ransac_max_iters,
        min_tracks=s.min_inliers,
        min_inliers=s.min_inliers,
        drop_excluded_landings=True,
    )


class SpatialKey(NamedTuple):
    """The frame whose spatial fill is carried into later targets (step 4)."""

    frame: int  # its index in the frames given to inpaint_video
    image: np.ndarray  # (H, W, 3) uint8, the frame as filled
    never: np.ndarray  # (H, W) bool, its pixels filled spatially


class InpaintResult(NamedTuple):
    frames: np.ndarray  # (T, H, W, 3) uint8, the filled video
    regions: np.ndarray  # (T, H, W) bool, the pixels that were filled
    unseen: np.ndarray  # (T, H, W) bool, filled spatially: no frame saw their background
    source_offset: np.ndarray | None = None  # (T, H, W) int16 with trace=True: |s − t| of the nearest source s that filled the pixel, 0 if none
    spatial_key: SpatialKey | None = None  # the key frame after the last target (pass it on to fill the next targets)


def inpaint_video(frames: np.ndarray, masks: np.ndarray, settings: dict[str, Any] | None = None,
                  targets: range | None = None, sources: np.ndarray | None = None,
                  trace: bool = False, spatial_key: SpatialKey | None = None) -> InpaintResult:  # fmt: skip
    """Built-in inpainter (see the module docstring).

    ``frames`` (T, H, W, 3) uint8, ``masks`` (T, H, W) bool arm masks. Outside the returned
    regions the output equals the input bit for bit. Only the frames in ``targets`` (default
    all) are filled; the others are sources only (the stage fills an episode block by block).
    ``sources`` (T,) bool: the frames whose background may be copied (default all). A frame
    whose mask is empty because the segmenter had nothing to go on is not known to be free
    of the person; copying from it would paste the arm back (a ghost), so the stage leaves
    such frames out (:func:`person_free`).

    ``trace``: also return, per fill pixel, how far in time its nearest source was
    (``source_offset``; for benchmarks: what the fill's error is made of).
    ``spatial_key``: the key frame whose spatial fill is carried into the first targets
    (step 4), as an earlier call over earlier targets returned it (index in these frames), so
    that filling an episode block by block gives what filling it whole does.
    """
    s = BuiltinInpainterSettings.from_dict(settings)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ShapeError("frames", "(T, H, W, 3) uint8", frames.shape)
    if masks.shape != frames.shape[:3]:
        raise ShapeError("masks", str(frames.shape[:3]), masks.shape)
    regions = fill_regions(masks, s.mask_dilation_px)
    occluded = fill_regions(masks, s.source_margin_px)
    num_frames, height, width = regions.shape
    gray = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames])
    registration = FrameTracker(gray, regions, _tracker_settings(s))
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
        box = _crop_box(ys, xs, s.context_px, height, width)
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
            if not _warp_free(~occluded[source], guess, box)[py, px][count < s.samples_per_pixel].any():
                continue  # by the chained frame-to-frame motion, this source sees none of the open pixels: not worth a fit
            H = registration.fit(source, t, guess)  # = registration.homography(source, t), the chain computed once
            if H is None:
                continue
            warped, seen = _warp_source(frames[source], ~occluded[source], H, box)
            opens = int((seen[py, px] > 0)[count < s.samples_per_pixel].sum())
            if not opens:
                continue  # this source sees none of the pixels still open
            if (s.flow_refine or s.gain_compensation) and opens >= REFINE_MIN_PX:
                warped, seen = refine_source(target_crop, crop_target, warped, seen, s, dis, ring)
            if s.max_context_error > 0 and context_error(target_crop, warped, (seen > 0) & ring & ~crop_target) > s.max_context_error:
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
                key = SpatialKey(t, out[t].copy(), unseen)  # most of this spatial fill is new: later targets carry it from here
    filled_px = int(regions.sum()) if targets is None else int(regions[targets.start : targets.stop].sum())
    log.debug("inpaint: %d fill pixels, %.1f %% filled spatially (never seen)",
              filled_px, 100.0 * never.sum() / max(filled_px, 1))  # fmt: skip
    return InpaintResult(out, regions, never, offsets, key)


def _crop_box(ys: np.ndarray, xs: np.ndarray, margin: int, height: int, width: int) -> tuple[int, int, int, int]:
    """[y0, y1) × [x0, x1): the region's bounding box grown by ``margin``, inside the image."""
    return (max(int(ys.min()) - margin, 0), min(int(ys.max()) + margin + 1, height),
            max(int(xs.min()) - margin, 0), min(int(xs.max()) + margin + 1, width))  # fmt: skip


def _crop_homography(H: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """``H`` composed with the translation into the target's crop ``box`` = (y0, y1, x0, x1)."""
    return np.array([[1.0, 0.0, -box[2]], [0.0, 1.0, -box[0]], [0.0, 0.0, 1.0]]) @ H


def _warp_free(free: np.ndarray, H: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """(h, w) uint8: a source's person-free pixels ``free`` warped by ``H`` into the crop ``box``."""
    y0, y1, x0, x1 = box
    return cv2.warpPerspective(free.astype(np.uint8), _crop_homography(H, box), (x1 - x0, y1 - y0), flags=cv2.INTER_NEAREST)


def _warp_source(frame: np.ndarray, free: np.ndarray, H: np.ndarray, box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The source frame and its person-free pixels warped by ``H`` into the target's crop
    ``box`` only (the homography composed with the crop's translation)."""
    y0, y1, x0, x1 = box
    warped = cv2.warpPerspective(frame, _crop_homography(H, box), (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR)
    return warped, _warp_free(free, H, box)


def context_ring(region: np.ndarray, context_px: int) -> np.ndarray:
    """``region`` (h, w) bool grown by ``context_px`` with a square element: the region and
    the band around it that the refinement, the gain and the context error read."""
    return cv2.dilate(region.astype(np.uint8), np.ones((2 * context_px + 1,) * 2, np.uint8)) > 0


def context_error(target: np.ndarray, warped: np.ndarray, band: np.ndarray) -> float:
    """Mean absolute difference (grey levels, over the RGB channels) between the target
    crop and a warped source on ``band``, the known pixels around the fill region; 0 where
    fewer than 16 are known (nothing to judge by)."""
    if int(band.sum()) < 16:
        return 0.0
    return float(np.mean(cv2.mean(cv2.absdiff(target, warped), band.astype(np.uint8))[:3]))


def refine_source(target: np.ndarray, region: np.ndarray, warped: np.ndarray, seen: np.ndarray,
                  s: BuiltinInpainterSettings, dis=None, near: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A homography-warped source crop made to fit the target crop better.

    - **Flow**: the homography is exact only for a rotating camera or a plane; the rest is
      parallax. DIS optical flow from the target to the warped source is measured where
      both are known (outside the region, seen in the source) and carried into the region
      by :func:`fill_flow` (parallax varies smoothly across a surface), then the source is
      resampled along it: w'(x) = w(x + f(x)).
    - **Gain**: the exposure and the speculars of steel and glass change with the view; a
      per-channel gain, the ratio of the target's to the source's mean over the ring of
      known pixels around the region (clipped to [0.67, 1.5]), matches them.

    ``near``: the region grown by ``context_px`` (the gain's ring), computed when not given.
    """
    if near is None:
        near = context_ring(region, s.context_px)
    known = (seen > 0) & ~region
    if known.sum() < 16:
        return warped, seen
    if s.flow_refine and dis is not None:
        flow = dis.calc(cv2.cvtColor(target, cv2.COLOR_RGB2GRAY), cv2.cvtColor(warped, cv2.COLOR_RGB2GRAY), None)
        if np.median(np.linalg.norm(flow[known], axis=1)) < FLOW_MIN_PX:
            return _gain(target, warped, known & near, s), seen  # registered already: flow would add noise
        flow = fill_flow(flow, known)
        h, w = region.shape
        mx = flow[..., 0] + np.arange(w, dtype=np.float32)[None, :]
        my = flow[..., 1] + np.arange(h, dtype=np.float32)[:, None]
        warped = cv2.remap(warped, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        seen = cv2.remap(seen, mx, my, cv2.INTER_NEAREST, borderValue=0)
        known = (seen > 0) & ~region
        if known.sum() < 16:
            return warped, seen
    return _gain(target, warped, known & near, s), seen


FLOW_FILL_SIGMAS_PX = (3.0, 9.0, 27.0, 81.0)  # normalised-convolution scales, finest first
FLOW_FILL_GRID_SIGMA_PX = 3.0  # a scale σ is blurred on a grid σ / this times coarser (the blur is then 3 px there)


def fill_flow(flow: np.ndarray, known: np.ndarray) -> np.ndarray:
    """(h, w, 2) flow with the unknown pixels interpolated from the known ones by
    normalised convolution, f(x) = (G_σ * (k f))(x) / (G_σ * k)(x), at the finest σ of
    :data:`FLOW_FILL_SIGMAS_PX` whose support reaches x (k = 1 where known). Much cheaper
    than an inpainting of each component and as smooth; pixels no scale reaches take the
    median known flow.

    The coarse scales are computed on a grid coarsened by σ / :data:`FLOW_FILL_GRID_SIGMA_PX`
    (area averages of k f and k, blurred there, bilinearly brought back): a Gaussian of σ
    passes nothing finer than its grid would hold, and a full-resolution blur of σ = 81 px
    cost most of the refinement's time."""
    out = flow.copy()
    weight = known.astype(np.float32)
    done = known.copy()
    weighted = flow * weight[..., None]
    for sigma in FLOW_FILL_SIGMAS_PX:
        den = _blurred(weight, sigma)
        take = ~done & (den > 1e-3)
        if take.any():
            num = _blurred(weighted, sigma)
            out[take] = num[take] / den[take][:, None]
            done |= take
        if done.all():
            return out
    out[~done] = np.median(flow[known], axis=0)
    return out


def _blurred(image: np.ndarray, sigma: float) -> np.ndarray:
    """``image`` convolved with G_σ, on a grid coarsened by σ / FLOW_FILL_GRID_SIGMA_PX when
    that is at least 2 (see :func:`fill_flow`)."""
    factor = int(sigma // FLOW_FILL_GRID_SIGMA_PX)
    if factor < 2:
        return cv2.GaussianBlur(image, (0, 0), sigma)
    size = (image.shape[1], image.shape[0])
    coarse = (max(1, -(-size[0] // factor)), max(1, -(-size[1] // factor)))
    small = cv2.resize(image, coarse, interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / factor)
    return cv2.resize(small, size, interpolation=cv2.INTER_LINEAR)


def _gain(target: np.ndarray, warped: np.ndarray, ring: np.ndarray, s: BuiltinInpainterSettings) -> np.ndarray:
    """``warped`` times the per-channel gain of :func:`refine_source` (unchanged when the
    gain is off or within 2 % of 1, where rounding would only add noise)."""
    if not s.gain_compensation or ring.sum() < 16:
        return warped
    ring_u8 = ring.astype(np.uint8)  # cv2.mean over a mask: a tenth of the time of boolean indexing
    gain = (np.array(cv2.mean(target, ring_u8)[:3]) + 1.0) / (np.array(cv2.mean(warped, ring_u8)[:3]) + 1.0)
    if np.abs(gain - 1.0).max() < 0.02:
        return warped
    return np.clip(warped * np.clip(gain, 0.67, 1.5), 0, 255).astype(np.uint8)


def person_free(frames: np.ndarray, masks: np.ndarray, max_person: float, prior=None) -> np.ndarray:
    """(T,) bool: the frames that may serve as sources. A frame with a mask is (its mask
    says where the person is); a frame without one only where the person prior
    (:class:`~ego2robot.visual.person_prior.PersonPrior`) calls less than ``max_person``
    of it a person: an empty mask may mean "no arm" or "arm not found"."""
    empty = ~masks.reshape(len(masks), -1).any(axis=1)
    usable = ~empty
    if not empty.any():
        return usable
    from ego2robot.visual.person_prior import PersonPrior, person_pixels

    if prior is None:
        prior = PersonPrior()
    for t in np.flatnonzero(empty):
        usable[t] = float(person_pixels(prior(frames[t])).mean()) < max_person
    return usable


def carry_spatial_fill(out: np.ndarray, key: SpatialKey, t: int, unseen: np.ndarray,
                       registration: FrameTracker, box: tuple[int, int, int, int]) -> np.ndarray:  # fmt: skip
    """The key frame's spatially filled pixels warped into target ``t`` by their homography,
    written into ``out[t]`` where ``t``'s ``unseen`` pixels fall on them (pixels one step
    inside the warped fill, where bilinear samples do not reach past it); returns the unseen
    pixels left for a spatial fill of their own (all of them when the frames cannot be
    registered)."""
    H = registration.fit(key.frame, t, registration.chained(key.frame, t))
    if H is None:
        return unseen
    warped, covered = _warp_source(key.image, key.never, H, box)
    covered = cv2.erode(covered, np.ones((3, 3), np.uint8)) > 0
    y0, y1, x0, x1 = box
    take = np.zeros_like(unseen)
    take[y0:y1, x0:x1] = covered & unseen[y0:y1, x0:x1]
    out[t][take] = warped[take[y0:y1, x0:x1]]
    return unseen & ~take


def fill_unseen(frame: np.ndarray, unseen: np.ndarray, region: np.ndarray, s: BuiltinInpainterSettings) -> np.ndarray:
    """Spatial fill of the pixels no frame saw (``s.spatial_method``). The temporally filled
    pixels are known context, except within ``spatial_seam_px`` of ``unseen``; the
    ``spatial_guard_px`` band just outside the fill region is not context either. Both are
    arm edges. Where the mask missed the arm's edge, the band outside the region holds skin
    or sleeve. A copied pixel next to the unseen ones came from a source in which it lay
    just beside the arm (that is why its neighbour was seen by no frame), where the source's
    own mask edge and motion blur leave the arm's colour (real desk clip: a red-minus-blue
    tint of +7 over the wall there, against −1 over the other copied pixels). The fill
    would spread that colour inward (Telea: a faint skin-coloured arm) or copy it
    (PatchMatch). The bands are filled too, from farther out, but only ``unseen`` pixels
    are kept by the caller.

    Only a crop around ``unseen`` is filled: for Telea its box grown by the wider band, the
    radius and a pixel (a pixel's fill reads known pixels within the radius); for PatchMatch
    grown by ``patch_context_px``, the scene it copies patches from. Outside that crop the
    frame is returned unchanged."""
    ys, xs = np.nonzero(unseen)
    if not len(ys):
        return frame.copy()
    guard, seam = max(s.spatial_guard_px, 0), max(s.spatial_seam_px, 0)
    context = max(guard, seam) + (s.spatial_radius_px + 1 if s.spatial_method == "telea" else max(s.patch_context_px, 2 * s.patch_radius_px + 1))
    y0, y1, x0, x1 = _crop_box(ys, xs, context, *unseen.shape)
    crop = (slice(y0, y1), slice(x0, x1))
    unknown = unseen[crop]
    if guard > 0:
        wide = region[max(y0 - guard, 0) : y1 + guard, max(x0 - guard, 0) : x1 + guard]  # the band of region pixels just outside the crop too
        grown = fill_regions(wide[None], guard)[0]
        oy, ox = y0 - max(y0 - guard, 0), x0 - max(x0 - guard, 0)
        grown = grown[oy : oy + (y1 - y0), ox : ox + (x1 - x0)]
        unknown = unknown | (grown & ~region[crop])
    if seam > 0:  # copied pixels next to the unseen ones (the crop holds all of them)
        unknown = unknown | fill_regions(unseen[crop][None], seam)[0]
    out = frame.copy()
    if s.spatial_method == "patchmatch":
        out[crop] = _patchmatch(np.ascontiguousarray(frame[crop]), unknown, s.patch_radius_px)
    else:
        out[crop] = cv2.inpaint(np.ascontiguousarray(frame[crop]), unknown.astype(np.uint8), s.spatial_radius_px, cv2.INPAINT_TELEA)
    return out


def _patchmatch(image: np.ndarray, hole: np.ndarray, radius: int) -> np.ndarray:
    """PatchMatch inpainting (Barnes et al. 2009, as PyPatchMatch implements it) of ``hole``
    in ``image`` from its other pixels, patches of (2 ``radius`` + 1)². Its random search is
    reseeded on every call, so the same input gives the same fill (reruns are bit-identical)."""
    try:
        from patchmatch import patch_match
    except ImportError as exc:  # installed by `make` (pyproject.toml)
        raise ConfigError("inpaint.settings.builtin.spatial_method",
                          f"'patchmatch' needs the pypatchmatch package ({exc}); or set it to 'telea'") from None  # fmt: skip
    patch_match.set_random_seed(0)
    return patch_match.inpaint(image, hole.astype(np.uint8), patch_size=radius)


def psnr(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB, peak 255) between uint8 images on ``where``."""
    diff = a[where].astype(np.float64) - b[where].astype(np.float64)
    mse = float(np.mean(diff**2)) if diff.size else 0.0
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)
