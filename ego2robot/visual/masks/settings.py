"""The ``masks`` section, the built-in segmenter's settings (``masks.settings.builtin``) and
``masks.postprocess``, typed by :mod:`ego2robot.settings` (no defaults in code; the schema
checks the ranges)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ego2robot.settings import section


@section("masks.settings.builtin")
@dataclass
class BuiltinSegmenterSettings:
    """Tunable numbers of the built-in segmenter (params.yaml ``masks.settings.builtin``)."""

    max_side_px: int  # working resolution: long side at most this many pixels
    bone_radius_m: float  # half-width of a drawn bone, metres (finger radius is ~8 mm)
    wrist_radius_m: float  # corridor half-width at the wrist, metres (forearm radius ~3 cm, plus slack)
    entry_halfwidth: float  # corridor half-width at the image border, fraction of min(H, W)
    background_offsets: tuple[int, ...]  # frames before/after t for the background
    motion_weak: float  # diff (grey levels) above which a pixel is probably moving
    motion_strong: float  # diff above which a pixel is moving for certain
    colour_bins: int  # histogram bins per RGB channel of the colour model
    colour_prob: float  # colour posterior above which a corridor pixel is probably person
    grabcut_iterations: int  # GrabCut iterations per frame
    passes: int  # colour-model passes (the second learns from the first's masks)
    person_prior: bool  # use the learned person prior (MediaPipe selfie segmentation)
    prior_seed: float  # prior above which a pixel seeds the person (with colour support)
    prior_probable: float  # prior above which a pixel is probably the person
    prior_region: float  # prior above which (grown by region_grow) GrabCut may put the person
    region_grow: float  # growth of the prior's region, fraction of min(H, W)
    arm_radius_m: float  # half-width of a drawn forearm / upper-arm bone, metres
    prior_min_precision: float  # the prior is trusted in a chunk only if this share of it lies in the arm corridors
    prior_attached: bool  # in a chunk where it is not trusted, keep the prior's components touching a hand
    prior_attached_max_area: float  # ...unless such a component covers more than this share of the frame
    shoulder_offset_m: tuple[float, ...]  # right shoulder in a head camera's frame (x mirrored for the left), metres
    entry_max_angle_deg: (
        float  # a frame uses the episode's entry point only within this angle of its shoulder direction
    )
    propagate_frames: int  # a mask is carried by optical flow into at most this many seedless frames either side
    lost_hand_carry_frames: int  # a hand lost while another is tracked: its own mask is carried at most this far
    forearm_colour: bool  # a frame's corridor may follow the hand's colour on to the border
    forearm_length_m: float  # strip scored per candidate forearm direction, metres at the wrist's depth
    forearm_colour_min: float  # hand-colour posterior every third of a strip must average to be the forearm
    forearm_colour_margin: float  # ...and by which it must beat the strip along the geometric direction


def builtin_segmenter_settings(settings: Mapping[str, Any] | BuiltinSegmenterSettings) -> BuiltinSegmenterSettings:
    """``settings`` (the whole ``masks.settings.builtin`` section) typed; a typed one as it is."""
    if isinstance(settings, BuiltinSegmenterSettings):
        return settings
    return BuiltinSegmenterSettings.from_params(settings)


@section("masks.postprocess")
@dataclass
class PostprocessSettings:
    """``masks.postprocess`` (:func:`~ego2robot.visual.masks.postprocess.postprocess_packed`)."""

    max_gap_fill_frames: int  # (i) gaps of at most this many frames filled from the neighbours
    min_area_ratio: float  # (ii) area below this share of the local median: the nearest valid mask
    median_window_frames: int  # (ii) the local median's window
    keep_own_pixels: bool  # (ii) a replaced frame keeps its own mask too
    close_kernel_px: int  # (iii) morphological close kernel size
    close_kernel_shape: str  # (iii) ellipse | rect | cross
    temporal_close_frames: int  # (iv) the temporal close's reach either side; 0 = off


def postprocess_settings(params: Mapping[str, Any] | PostprocessSettings) -> PostprocessSettings:
    """``params`` (the whole ``masks.postprocess`` section) typed; a typed one as it is."""
    if isinstance(params, PostprocessSettings):
        return params
    return PostprocessSettings.from_params(params)


@section("masks")
@dataclass
class MasksSettings:
    """The ``masks`` section as one job reads it. Its sub-sections stay mappings here and are
    typed where they are used (:class:`BuiltinSegmenterSettings`, :class:`PostprocessSettings`,
    ``envelope.EnvelopeSettings``, ``hand_calibration.CalibrationSettings``), so a job that
    needs only some of them does not import the others' code."""

    segmenter: str  # plug-in name (entry point group ego2robot.segmenters); builtin = CPU
    settings: dict[str, Any]  # per plug-in, keyed by name
    text_prompt: str  # A.4: the plug-in segmenter's text prompt
    anchor: str  # A.4: the prompt frame of a chunk (first | middle | last)
    chunk_frames: int  # A.4: chunk length
    chunk_overlap_frames: int  # A.4: chunk overlap, OR-merged
    person_envelope: dict[str, Any]
    # None in A.1's mask filter (config.mask_filter_params): Path B's hands are the landmarker's already
    calibrate_recorded_hands: dict[str, Any] | None
    postprocess: dict[str, Any]


def masks_settings(params: Mapping[str, Any] | MasksSettings) -> MasksSettings:
    """``params`` (the ``masks`` section, or a job's version of it) typed; a typed one as it is."""
    return params if isinstance(params, MasksSettings) else MasksSettings.from_params(params)
