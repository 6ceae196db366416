"""The built-in inpainter's settings (params.yaml ``inpaint.settings.builtin``) and the
stage's memory window they set (:func:`inpaint_context_frames`)."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

from ego2robot.errors import ConfigError

SPATIAL_METHODS = ("patchmatch", "telea")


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


def inpaint_context_frames(inpaint: dict[str, Any]) -> int:
    """Frames either side of a block of inpaint targets that the inpainter reads (the
    stage's memory window, docs/scale.md): the built-in's ``max_offset_frames``, a
    plug-in's ``context_frames`` setting (default 40)."""
    name = inpaint["method"]
    settings = (inpaint.get("settings") or {}).get(name) or {}
    if name == "builtin":
        if "max_offset_frames" not in settings:  # partial settings: the built-in's default
            return BuiltinInpainterSettings.max_offset_frames
        return int(settings["max_offset_frames"])
    return int(settings.get("context_frames", 40))
