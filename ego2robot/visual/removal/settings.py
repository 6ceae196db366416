"""The ``inpaint`` section and the built-in inpainter's settings (``inpaint.settings.builtin``),
typed by :mod:`ego2robot.settings` (no defaults in code), and the stage's memory window they
set (:func:`inpaint_context_frames`).

A plug-in inpainter's settings (``inpaint.settings.<name>``) carry two keys the stage itself
reads: ``mask_dilation`` (pixels the arm mask is grown by into the fill region) and
``context_frames`` (frames either side of a block of targets the plug-in is given)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ego2robot.errors import ConfigError
from ego2robot.settings import section

SPATIAL_METHODS = ("patchmatch", "telea")


@section("inpaint.settings.builtin")
@dataclass(frozen=True)
class BuiltinInpainterSettings:
    """Knobs of the built-in inpainter (``inpaint.settings.builtin`` in ``params.yaml``)."""

    mask_dilation_px: int  # fill-region growth around the arm mask (px)
    max_offset_frames: int  # farthest source frame considered, either side
    max_sources: int  # source frames warped per target frame at most
    near_sources: int  # of which the nearest in time, all of them; the rest spread geometrically over the range
    samples_per_pixel: int  # frames whose background is median-combined per pixel
    source_margin_px: int  # a source pixel this close to its own frame's arm mask is not used
    min_offset_frames: int  # nearer frames mostly show the arm where it is now
    max_corners: int  # corners tracked per frame pair
    corner_margin_px: int  # corners this close to a fill region are skipped (occluder edges move with it)
    ransac_px: float  # RANSAC reprojection threshold of the homography (px)
    ransac_max_iters: (
        int  # RANSAC iterations at most per homography (OpenCV's 2000 took 40 % of the fill's time, for the same fill)
    )
    max_context_error: float  # a warped source whose band around the region differs from the target's by more (mean |Δ|, grey levels) is misregistered: not copied
    min_inliers: int  # homographies with fewer inlier tracks are not trusted
    spatial_method: str  # never-seen pixels: "telea" (cv2.inpaint) or "patchmatch" (scene texture; docs/visual.md)
    spatial_radius_px: int  # cv2.inpaint neighbourhood for never-seen pixels (telea)
    patch_radius_px: int  # PatchMatch patch radius: (2r + 1)² pixels compared (patchmatch)
    patch_context_px: int  # PatchMatch copies from the scene this far around the never-seen pixels (patchmatch)
    spatial_carry: bool  # a spatial fill is carried into later targets from its key frame (module docstring, step 4)
    spatial_guard_px: int  # pixels this close outside the region are not spatial context (a missed arm edge)
    spatial_seam_px: int  # copied pixels this close to the unseen ones are not spatial context (a source's arm edge)
    flow_refine: bool  # align each warped source to the target by DIS optical flow (parallax the homography leaves)
    gain_compensation: bool  # match each warped source's colour to the target's around the region (exposure, speculars)
    context_px: int  # the band around the region that registration refinement and gain read
    unmasked_source_max_person: (
        float  # a frame without a mask is a source only if the person prior finds less of the frame than this
    )

    def __post_init__(self) -> None:
        if self.spatial_method not in SPATIAL_METHODS:
            raise ConfigError(
                "inpaint.settings.builtin.spatial_method",
                f"expected one of {list(SPATIAL_METHODS)}, got {self.spatial_method!r}",
            )


def builtin_inpainter_settings(settings: Mapping[str, Any] | BuiltinInpainterSettings) -> BuiltinInpainterSettings:
    """``settings`` (the whole ``inpaint.settings.builtin`` section) typed; a typed one as it is."""
    if isinstance(settings, BuiltinInpainterSettings):
        return settings
    return BuiltinInpainterSettings.from_params(settings)


@section("inpaint")
@dataclass(frozen=True)
class InpaintSettings:
    """The ``inpaint`` section as the inpaint job reads it."""

    method: str  # plug-in name (entry point group ego2robot.inpainters); builtin = CPU
    block_frames: int  # targets filled per block (memory follows the block, docs/scale.md)
    # None in the inpaint job's section: the switch acts through the rule's inputs (the
    # adjacent episodes), read by the workflow (workflow/rules/visual.smk)
    adjacent_episodes: bool | None
    settings: dict[str, Any]  # per plug-in, keyed by name

    def plugin_setting(self, key: str) -> Any:
        """A plug-in's ``inpaint.settings.<method>.<key>`` that the stage reads, or a
        one-line :class:`ConfigError` naming it."""
        value = (self.settings.get(self.method) or {}).get(key)
        if value is None:
            raise ConfigError(
                f"inpaint.settings.{self.method}.{key}",
                "missing: a plug-in inpainter's settings give mask_dilation and context_frames",
            )
        return value


def inpaint_settings(params: Mapping[str, Any] | InpaintSettings) -> InpaintSettings:
    """``params`` (the ``inpaint`` section, or the job's version of it) typed; a typed one as it is."""
    return params if isinstance(params, InpaintSettings) else InpaintSettings.from_params(params)


def inpaint_context_frames(inpaint: Mapping[str, Any] | InpaintSettings) -> int:
    """Frames either side of a block of inpaint targets that the inpainter reads (the
    stage's memory window, docs/scale.md): the built-in's ``max_offset_frames``, a
    plug-in's ``context_frames`` setting."""
    inpaint = inpaint_settings(inpaint)
    if inpaint.method == "builtin":
        return int(inpaint.settings["builtin"]["max_offset_frames"])
    return int(inpaint.plugin_setting("context_frames"))
