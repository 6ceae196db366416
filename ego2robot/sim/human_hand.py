"""A kinematic human hand with 21 keypoints in OpenPose/MANO order.

Hand frame (right hand): origin at the wrist keypoint, x distal (toward the fingers), z
dorsal (out of the back of the hand), y = z × x, which points to the thumb side. The left
hand is the mirror image (y → −y), so the same joint angles give a mirrored pose.

One scalar drives the pose: the closure ``alpha`` ∈ [0, 1]. At 0 the hand is open; at 1
the thumb tip meets the virtual fingertip ``0.7 · index tip + 0.3 · middle tip`` (a pinch).
Joint angles interpolate linearly in between, so bone lengths never change.

Keypoints: 0 wrist; 1–4 thumb CMC, MCP, IP, tip; 5–8 index MCP, PIP, DIP, tip; 9–12
middle; 13–16 ring; 17–20 little.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import least_squares

# Bones as (parent, child) keypoint pairs; every bone is drawn as one capsule.
BONES: tuple[tuple[int, int], ...] = (
    (1, 2),
    (2, 3),
    (3, 4),
    (5, 6),
    (6, 7),
    (7, 8),
    (9, 10),
    (10, 11),
    (11, 12),
    (13, 14),
    (14, 15),
    (15, 16),
    (17, 18),
    (18, 19),
    (19, 20),
)

# Finger base (MCP) positions in the right-hand frame (m), spread about z (rad), phalanx
# lengths (m) and the joint angles at full closure (rad); adult hand proportions.
_FINGERS = {
    "index": ((0.090, 0.024, 0.0), 0.06, (0.040, 0.024, 0.020), (0.87, 0.70, 0.35)),
    "middle": ((0.093, 0.004, 0.0), 0.0, (0.045, 0.027, 0.021), (0.95, 0.75, 0.35)),
    "ring": ((0.087, -0.015, 0.0), -0.06, (0.042, 0.025, 0.020), (1.20, 1.10, 0.60)),
    "little": ((0.077, -0.032, 0.0), -0.14, (0.033, 0.019, 0.018), (1.30, 1.20, 0.65)),
}
_FINGER_OPEN = (0.10, 0.10, 0.05)
_THUMB_CMC = np.array([0.033, 0.026, -0.018])
_THUMB_LENGTHS = (0.046, 0.034, 0.028)
# Thumb parameters (swing about z, roll about x, three flexions), open pose.
_THUMB_OPEN = np.array([0.95, -0.35, 0.10, 0.10, 0.10])
VIRTUAL_FINGERTIP_WEIGHTS = (0.7, 0.3)  # the pinch target of the scripted hand (Eq. 1)

RADII = {"thumb": 0.0095, "index": 0.0085, "middle": 0.0088, "ring": 0.0082, "little": 0.0074}


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _chain(base: np.ndarray, frame: np.ndarray, lengths, flexions) -> list[np.ndarray]:
    """Keypoints of a planar chain: each joint flexes about the frame's y axis (toward −z)."""
    points = [base]
    angle = 0.0
    for length, flex in zip(lengths, flexions):
        angle += flex
        points.append(points[-1] + length * (frame @ _rot_y(angle) @ np.array([1.0, 0, 0])))
    return points


def _fingers(closure: float) -> dict[str, list[np.ndarray]]:
    out = {}
    for name, (mcp, spread, lengths, closed) in _FINGERS.items():
        flex = [(1 - closure) * o + closure * c for o, c in zip(_FINGER_OPEN, closed)]
        out[name] = _chain(np.array(mcp), _rot_z(spread), lengths, flex)
    return out


def _thumb(params: np.ndarray) -> list[np.ndarray]:
    swing, roll, *flex = params
    return _chain(_THUMB_CMC, _rot_z(swing) @ _rot_x(roll), _THUMB_LENGTHS, flex)


def _virtual_fingertip(fingers: dict[str, list[np.ndarray]]) -> np.ndarray:
    w_index, w_middle = VIRTUAL_FINGERTIP_WEIGHTS
    return w_index * fingers["index"][-1] + w_middle * fingers["middle"][-1]


@functools.lru_cache(maxsize=1)
def _thumb_closed() -> np.ndarray:
    """Thumb parameters whose tip reaches the virtual fingertip of the closed fingers."""
    target = _virtual_fingertip(_fingers(1.0))

    def residual(p: np.ndarray) -> np.ndarray:
        tip = _thumb(p)[-1]
        return np.concatenate([tip - target, 1e-3 * (p - _THUMB_OPEN)])

    solution = least_squares(residual, _THUMB_OPEN, bounds=([-1, -2, -0.2, -0.2, -0.2], [2, 1, 1.4, 1.4, 1.4]))
    if np.linalg.norm(_thumb(solution.x)[-1] - target) > 1e-3:
        raise RuntimeError("hand model: the thumb cannot reach the virtual fingertip")
    return solution.x


def hand_keypoints(alpha: float, side: str) -> np.ndarray:
    """(21, 3) keypoints in the hand frame for closure ``alpha`` of the ``side`` hand."""
    alpha = float(np.clip(alpha, 0.0, 1.0))
    fingers = _fingers(alpha)
    thumb = _thumb((1 - alpha) * _THUMB_OPEN + alpha * _thumb_closed())
    points = [np.zeros(3), *thumb]
    for name in ("index", "middle", "ring", "little"):
        points.extend(fingers[name])
    keypoints = np.array(points)
    if side == "left":
        keypoints[:, 1] *= -1.0
    elif side != "right":
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return keypoints


def pinch_width(keypoints: np.ndarray) -> float:
    """Distance between thumb tip and virtual fingertip (the retargeted gripper width)."""
    w_index, w_middle = VIRTUAL_FINGERTIP_WEIGHTS
    vf = w_index * keypoints[8] + w_middle * keypoints[12]
    return float(np.linalg.norm(keypoints[4] - vf))


@functools.lru_cache(maxsize=1)
def _width_table() -> tuple[np.ndarray, np.ndarray]:
    alphas = np.linspace(0.0, 1.0, 401)
    widths = np.array([pinch_width(hand_keypoints(a, "right")) for a in alphas])
    return alphas, widths


def closure_for_width(width: float) -> float:
    """The closure whose pinch width equals ``width`` (clamped to the hand's range)."""
    alphas, widths = _width_table()
    # Widths fall monotonically with closure; np.interp wants increasing x.
    return float(np.interp(width, widths[::-1], alphas[::-1]))


def bone_radius(child: int) -> float:
    """Capsule radius of the bone ending at keypoint ``child``."""
    finger = ("thumb", "index", "middle", "ring", "little")[(child - 1) // 4]
    return RADII[finger]
