"""Where the person can be, from the skeleton (``masks.person_envelope``).

Two bounds, both drawn in perspective (each bone swept by a sphere, its image a tapered
capsule: :func:`~ego2robot.visual.masks.skeleton.draw_arms`,
:func:`~ego2robot.visual.masks.skeleton.draw_bones`):

- **The grip** (every source with hand keypoints): within ``grip_m`` of a fingertip, only
  what lies within ``hand_m`` of a hand's bones is the person. What the hand holds is
  there, and the segmenter's motion and colour cues take it with the hand that moves it (the
  synthetic bimanual episode: 39 % of the carried objects masked). The robot's gripper is
  composited holding it, so it must stay in the video.
- **The recorded arm** (sources that record it, EgoDex's shoulder, elbow and wrist): no
  pixel farther than ``arm_m`` from the arm's bones (a forearm's radius, a loose sleeve, the
  recording's error), narrowing along the forearm to ``wrist_m`` at the wrist, or farther
  than ``hand_m`` from the hand's bones is the person. A recorded elbow comes from a body
  model and can point elsewhere than the forearm where the arm reaches forward (EgoDex
  basic_pick_and_place: the recorded right forearm runs to the bottom corner, the real one
  to the right border), so each hand's own axis continued past the wrist (middle knuckle →
  wrist, ``forearm_length_m``, widening from ``wrist_m`` to ``arm_m``) is in it as well.
  Beyond lie the table the segmenter's colour model and the person prior take for skin
  (EgoDex open_close: 28 % of the frame masked) and the box the hands hold.

The masks stage keeps every segmenter's masks inside (after the A.4 post-processing, whose
temporal close adds where the hand was a few frames before, over what it holds), and the
built-in segmenter also keeps its corridors and its person prior inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.settings import section

FINGERTIPS = (4, 8, 12, 16, 20)


@section("masks.person_envelope")
@dataclass(frozen=True)
class EnvelopeSettings:
    """``masks.person_envelope`` in ``params.yaml`` (metres; no defaults: :mod:`ego2robot.settings`)."""

    enabled: bool
    hand_m: float
    grip_m: float
    arm_m: float
    wrist_m: float
    forearm_length_m: float


def _usable(keypoints: np.ndarray) -> bool:
    return bool(np.isfinite(keypoints).all() and (keypoints[:, 2] > 0).all())


def grip_guard(
    shape: tuple[int, int], hands: list[np.ndarray], K: np.ndarray, settings: EnvelopeSettings
) -> np.ndarray:
    """(H, W) bool: the pixels near a grip that are not the person — within ``grip_m`` of a
    fingertip of one of the frame's hands (21, 3, camera frame), farther than ``hand_m`` from
    every hand's bones."""
    import cv2

    from ego2robot.geometry.camera import project
    from ego2robot.visual.masks.skeleton import draw_bones

    near = np.zeros(shape, np.uint8)
    person = np.zeros(shape, bool)
    f = float(K[1, 1])
    for keypoints in hands:
        if not _usable(keypoints):
            continue
        person |= draw_bones(shape, keypoints, K, settings.hand_m)
        for tip, (u, v) in zip(FINGERTIPS, project(keypoints[list(FINGERTIPS)], K)):
            r = f * settings.grip_m / float(keypoints[tip, 2])
            if -r <= u < shape[1] + r and -r <= v < shape[0] + r:
                cv2.circle(near, (int(round(u)), int(round(v))), max(1, int(round(r))), 1, -1)
    return (near > 0) & ~person


def recorded_envelope(
    shape: tuple[int, int], hands: list[np.ndarray], arms: list[np.ndarray], K: np.ndarray, settings: EnvelopeSettings
) -> np.ndarray | None:
    """(H, W) bool: the recorded arms' (k, 3, shoulder → wrist) and hands' (21, 3) envelope of
    one frame (module docstring); None where no arm is recorded in the frame."""
    from ego2robot.visual.masks.skeleton import draw_arms, draw_bones

    out = np.zeros(shape, bool)
    recorded = False
    for chain in arms:
        if np.isfinite(chain).all(axis=1).sum() >= 2:
            out |= draw_arms(shape, chain, K, settings.arm_m, settings.wrist_m)
            recorded = True
    if not recorded:
        return None
    for keypoints in hands:
        if _usable(keypoints):
            out |= draw_bones(shape, keypoints, K, settings.hand_m)
            axis = keypoints[0] - keypoints[9]
            length = float(np.linalg.norm(axis))
            if length > 1e-6:
                forearm = np.stack([keypoints[0] + settings.forearm_length_m * axis / length, keypoints[0]])
                out |= draw_arms(shape, forearm, K, settings.arm_m, settings.wrist_m)
    return out


def allowed(
    shape: tuple[int, int], hands: list[np.ndarray], arms: list[np.ndarray], K: np.ndarray, settings: EnvelopeSettings
) -> np.ndarray | None:
    """(H, W) bool: where the person may be in one frame — inside the recorded envelope where
    an arm is recorded, outside the grip guard everywhere; None where the frame has neither
    a usable hand nor a recorded arm (nothing bounds it)."""
    usable = [kp for kp in hands if _usable(kp)]
    envelope = recorded_envelope(shape, usable, arms, K, settings)
    if envelope is None and not usable:
        return None
    out = np.ones(shape, bool) if envelope is None else envelope
    if usable:
        out &= ~grip_guard(shape, usable, K, settings)
    return out


def episode_allowed(
    shape: tuple[int, int],
    hands: dict[str, tuple[np.ndarray, np.ndarray]],
    arms: dict[str, np.ndarray],
    K: np.ndarray,
    settings: EnvelopeSettings,
    grip: bool = True,
) -> np.ndarray:
    """(T, H, W) bool :func:`allowed` of every frame (without the grip guard unless ``grip``),
    all True where nothing bounds it; ``hands`` side → ((T, 21, 3) keypoints, (T,) usable),
    ``arms`` side → (T, k, 3)."""
    T = len(next(iter(arms.values()))) if arms else len(next(iter(hands.values()))[0])
    out = np.ones((T, *shape), bool)
    for t in range(T):
        usable = [kp[t] for kp, ok in hands.values() if ok[t]]
        chains = [chain[t] for chain in arms.values()]
        frame = (
            allowed(shape, usable, chains, K, settings)
            if grip
            else recorded_envelope(shape, usable, chains, K, settings)
        )
        if frame is not None:
            out[t] = frame
    return out
