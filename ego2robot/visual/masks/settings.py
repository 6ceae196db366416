"""The built-in segmenter's settings (params.yaml ``masks.settings.builtin``) and their parser."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

from ego2robot.errors import ConfigError


@dataclass(frozen=True)
class BuiltinSegmenterSettings:
    """Tunable numbers of the built-in segmenter (params.yaml ``masks.settings.builtin``)."""

    max_side_px: int = 480  # working resolution: long side at most this many pixels
    bone_radius_m: float = 0.005  # half-width of a drawn bone, metres (finger radius is ~8 mm)
    wrist_radius_m: float = 0.06  # corridor half-width at the wrist, metres (forearm radius ~3 cm, plus slack)
    entry_halfwidth: float = 0.3  # corridor half-width at the image border, fraction of min(H, W)
    background_offsets: tuple[int, ...] = (12, 20, 30, 45, 60)  # frames before/after t for the background
    motion_weak: float = 15.0  # diff (grey levels) above which a pixel is probably moving
    motion_strong: float = 40.0  # diff above which a pixel is moving for certain
    colour_bins: int = 32  # histogram bins per RGB channel of the colour model
    colour_prob: float = 0.5  # colour posterior above which a corridor pixel is probably person
    grabcut_iterations: int = 4  # GrabCut iterations per frame
    passes: int = 2  # colour-model passes (the second learns from the first's masks)
    person_prior: bool = True  # use the learned person prior (MediaPipe selfie segmentation)
    prior_seed: float = 0.8  # prior above which a pixel seeds the person (with colour support)
    prior_probable: float = 0.4  # prior above which a pixel is probably the person
    prior_region: float = 0.15  # prior above which (grown by region_grow) GrabCut may put the person
    region_grow: float = 0.06  # growth of the prior's region, fraction of min(H, W)
    arm_radius_m: float = 0.045  # half-width of a drawn forearm / upper-arm bone, metres
    prior_min_precision: float = 0.5  # the prior is trusted in a chunk only if this share of it lies in the arm corridors
    prior_attached: bool = True  # in a chunk where it is not trusted, keep the prior's components touching a hand
    prior_attached_max_area: float = 0.2  # ...unless such a component covers more than this share of the frame
    shoulder_offset_m: tuple[float, ...] = (0.18, 0.25, 0.0)  # right shoulder in a head camera's frame (x mirrored for the left), metres
    entry_max_angle_deg: float = 45.0  # a frame uses the episode's entry point only within this angle of its shoulder direction
    propagate_frames: int = 15  # a mask is carried by optical flow into at most this many seedless frames either side
    lost_hand_carry_frames: int = 45  # a hand lost while another is tracked: its own mask is carried at most this far
    forearm_colour: bool = True  # a frame's corridor may follow the hand's colour on to the border
    forearm_length_m: float = 0.25  # strip scored per candidate forearm direction, metres at the wrist's depth
    forearm_colour_min: float = 0.5  # hand-colour posterior every third of a strip must average to be the forearm
    forearm_colour_margin: float = 0.15  # ...and by which it must beat the strip along the geometric direction


def resolve_settings(settings: dict[str, Any] | None) -> BuiltinSegmenterSettings:
    """Defaults overridden by name from ``settings``; an unknown key is a ConfigError."""
    defaults = BuiltinSegmenterSettings()
    known = {f.name for f in fields(BuiltinSegmenterSettings)}
    overrides: dict[str, Any] = {}
    for key, value in (settings or {}).items():
        name = f"masks.settings.builtin.{key}"
        if key not in known:
            raise ConfigError(name, "unknown setting")
        try:  # YAML gives lists and may give 4 for 4.0: cast to the default's type
            if key == "background_offsets":
                value = tuple(int(v) for v in value)
                positive = bool(value) and all(v > 0 for v in value)
            elif key == "shoulder_offset_m":
                value = tuple(float(v) for v in value)
                positive = len(value) == 3
            elif key in ("person_prior", "forearm_colour", "prior_attached"):
                value, positive = bool(value), True
            elif key in ("propagate_frames", "lost_hand_carry_frames"):
                value = int(value)
                positive = value >= 0
            else:
                value = type(getattr(defaults, key))(value)
                positive = value > 0
        except (TypeError, ValueError):
            raise ConfigError(name, f"not a valid value: {value!r}") from None
        if not positive:
            raise ConfigError(name, f"must be positive, got {value!r}")
        overrides[key] = value
    return replace(defaults, **overrides)
