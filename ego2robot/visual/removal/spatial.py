"""The pixels no frame saw, filled from the frame itself (step 4 of :mod:`ego2robot.visual.removal.fill`).

Telea's ``cv2.inpaint`` or PatchMatch over a crop around them (:func:`fill_unseen`), a spatial
fill carried from its key frame into later targets (:func:`carry_spatial_fill`), and the
single-frame baseline the benchmarks compare against (:func:`inpaint_spatial`).
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from ego2robot.errors import ConfigError
from ego2robot.visual.homography import FrameTracker
from ego2robot.visual.removal.regions import fill_regions
from ego2robot.visual.removal.registration import crop_box, warp_source
from ego2robot.visual.removal.settings import BuiltinInpainterSettings


def inpaint_spatial(frame: np.ndarray, region: np.ndarray, radius: int = 5) -> np.ndarray:
    """Single-frame baseline: ``cv2.inpaint`` (Telea) over ``region``; other pixels copied."""
    if not region.any():
        return frame.copy()
    filled = cv2.inpaint(frame, region.astype(np.uint8), radius, cv2.INPAINT_TELEA)
    out = frame.copy()
    out[region] = filled[region]
    return out


class SpatialKey(NamedTuple):
    """The frame whose spatial fill is carried into later targets (step 4)."""

    frame: int  # its index in the frames given to inpaint_video
    image: np.ndarray  # (H, W, 3) uint8, the frame as filled
    never: np.ndarray  # (H, W) bool, its pixels filled spatially


def carry_spatial_fill(
    out: np.ndarray,
    key: SpatialKey,
    t: int,
    unseen: np.ndarray,
    registration: FrameTracker,
    box: tuple[int, int, int, int],
) -> np.ndarray:
    """The key frame's spatially filled pixels warped into target ``t`` by their homography,
    written into ``out[t]`` where ``t``'s ``unseen`` pixels fall on them (pixels one step
    inside the warped fill, where bilinear samples do not reach past it); returns the unseen
    pixels left for a spatial fill of their own (all of them when the frames cannot be
    registered)."""
    H = registration.fit(key.frame, t, registration.chained(key.frame, t))
    if H is None:
        return unseen
    warped, covered = warp_source(key.image, key.never, H, box)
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
    context = max(guard, seam) + (
        s.spatial_radius_px + 1 if s.spatial_method == "telea" else max(s.patch_context_px, 2 * s.patch_radius_px + 1)
    )
    y0, y1, x0, x1 = crop_box(ys, xs, context, *unseen.shape)
    crop = (slice(y0, y1), slice(x0, x1))
    unknown = unseen[crop]
    if guard > 0:
        wide = region[
            max(y0 - guard, 0) : y1 + guard, max(x0 - guard, 0) : x1 + guard
        ]  # the band of region pixels just outside the crop too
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
        out[crop] = cv2.inpaint(
            np.ascontiguousarray(frame[crop]), unknown.astype(np.uint8), s.spatial_radius_px, cv2.INPAINT_TELEA
        )
    return out


def _patchmatch(image: np.ndarray, hole: np.ndarray, radius: int) -> np.ndarray:
    """PatchMatch inpainting (Barnes et al. 2009, as PyPatchMatch implements it) of ``hole``
    in ``image`` from its other pixels, patches of (2 ``radius`` + 1)². Its random search is
    reseeded on every call, so the same input gives the same fill (reruns are bit-identical)."""
    try:
        from patchmatch import patch_match
    except ImportError as exc:  # installed by `make` (pyproject.toml)
        raise ConfigError(
            "inpaint.settings.builtin.spatial_method",
            f"'patchmatch' needs the pypatchmatch package ({exc}); or set it to 'telea'",
        ) from None
    patch_match.set_random_seed(0)
    return patch_match.inpaint(image, hole.astype(np.uint8), patch_size=radius)
