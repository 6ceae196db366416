"""App. A.1 filtering and association of per-frame detections into a left and a right track.

1. Mask filter: a detection whose projected keypoints fall outside the person mask for
   more than ``drop_fraction`` (80 %) of them is dropped (:func:`drop_outside_mask`).
2. Association (:func:`associate`): the seed frame is the one with the highest combined
   score (best left + best right detection by label); there each detection keeps its
   label. From the seed, frames are visited forward, then backward; every detection goes to
   the hand whose previous wrist (last assigned, image space) is nearest (ℓ2); when two
   detections compete for one hand the higher score wins and the other takes the other
   hand if that is still free. A hand not seen yet is matched by label.
3. Naming (:func:`name_runs`, our addition): the two tracks are cut into *runs* — where a
   track is lost for more than ``break_gap_frames``, jumps by more than ``break_hand_sizes``
   hand sizes, or passes within ``crossing_hand_sizes`` of the other hand (where nearest-wrist
   continuity can swap the two) — and each run is named left or right from all of its
   frames: the estimator's handedness (± its score) and, in a head camera, the side of the
   image the forearm leaves it by (the line from the middle knuckle through the wrist, cut
   at the image border: the right forearm leaves on the right half). Runs that share frames
   take different names; of the two namings of each such group the one the evidence favours
   wins. A.1's seed frame trusts one frame's labels for the whole video; this undoes a swap
   anywhere (docs/path-b.md, "Left and right").
4. Jump filter (:func:`jump_filter`): after association, frames whose 3D wrist speed
   exceeds max(4 × median speed, 0.003 m/frame) are removed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.hands.detection import Detection
from ego2robot.settings import section

SIDES = ("left", "right")


@section("hands.labels")
@dataclass
class NamingSettings:
    """``hands.labels`` in ``params.yaml`` (:func:`name_runs`; no defaults: :mod:`ego2robot.settings`)."""

    handedness_weight: float  # evidence per detection: ± its handedness score times this
    forearm_weight: float  # ± this where the forearm leaves the image (0: footage not from a head camera)
    break_gap_frames: int  # a track lost this long starts a new run
    break_hand_sizes: float  # a wrist jump over (this + 0.5 per frame apart) hand sizes starts a new run
    crossing_hand_sizes: float  # the two wrists this close start new runs on both


@section("hands.confirm")
@dataclass
class ConfirmSettings:
    """``hands.confirm`` in ``params.yaml`` (:func:`confirm_recovered`)."""

    max_gap_frames: int
    gate_hand_sizes: float
    gate_per_frame: float
    max_size_ratio: float
    min_frames: int


@section("hands.jump_filter")
@dataclass
class JumpFilterSettings:
    """``hands.jump_filter`` in ``params.yaml`` (:func:`jump_filter`)."""

    median_factor: float
    floor_m_per_frame: float


def drop_outside_mask(detections: list[Detection], mask: np.ndarray, drop_fraction: float) -> list[Detection]:
    """The detections with at most ``drop_fraction`` of their keypoints outside ``mask``."""
    H, W = mask.shape
    kept = []
    for det in detections:
        uv = np.round(det.keypoints_2d).astype(int)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
        hit = np.zeros(len(uv), bool)
        hit[inside] = mask[uv[inside, 1], uv[inside, 0]]
        if (~hit).mean() <= drop_fraction:
            kept.append(det)
    return kept


def _seed(frames: list[list[Detection]]) -> int:
    def combined(dets: list[Detection]) -> float:
        return sum(max((d.score for d in dets if d.label == side), default=0.0) for side in SIDES)

    return int(np.argmax([combined(d) for d in frames])) if frames else 0


def _assign(dets: list[Detection], last: dict[str, np.ndarray | None]) -> dict[str, Detection]:
    """One frame: each detection → the hand with the nearest previous wrist; when two
    compete for one hand the higher score wins and the other is dropped.

    A hand not seen yet takes a detection with its label that is far (over four hand
    lengths) from the known hand's last wrist: that is the second hand coming into view,
    not a duplicate of the first.
    """
    out: dict[str, Detection] = {}
    for det in sorted(dets, key=lambda d: -d.score):
        wrist = det.keypoints_2d[0]
        known = [s for s in SIDES if last[s] is not None]
        if not known:
            side = det.label if det.label not in out else next((s for s in SIDES if s not in out), None)
        else:
            side = min(known, key=lambda s: float(np.linalg.norm(wrist - last[s])))
            gate = 4.0 * float(np.linalg.norm(det.keypoints_2d[9] - det.keypoints_2d[0]))
            unseen = last[det.label] is None and det.label not in out
            if unseen and np.linalg.norm(wrist - last[side]) > gate:
                side = det.label
        if side is not None and side not in out:
            out[side] = det
    return out


def forearm_exit_x(det: Detection, size: tuple[int, int]) -> float:
    """Where the forearm leaves a ``size`` = (width, height) image, as x in [−1, 1] from the
    image centre (−1 = the left border): the ray from the middle knuckle (9) through the wrist
    (0), followed from the wrist to the border. NaN when the two coincide."""
    width, height = size
    wrist = det.keypoints_2d[0]
    direction = wrist - det.keypoints_2d[9]
    norm = float(np.linalg.norm(direction))
    if not np.isfinite(norm) or norm < 1e-6:
        return float("nan")
    direction = direction / norm
    steps = [((width if direction[0] > 0 else 0.0) - wrist[0]) / direction[0]] if abs(direction[0]) > 1e-9 else []
    if abs(direction[1]) > 1e-9:
        steps.append(((height if direction[1] > 0 else 0.0) - wrist[1]) / direction[1])
    x = wrist[0] + max(0.0, min(steps)) * direction[0]
    return float(np.clip(2.0 * x / width - 1.0, -1.0, 1.0))


def side_evidence(det: Detection, size: tuple[int, int] | None, settings: NamingSettings) -> float:
    """How much one detection says "right" (> 0) or "left" (< 0): its handedness label
    weighted by its score, plus the forearm's side (:func:`forearm_exit_x`, saturating at a
    quarter of the width from the centre) where the image size is known."""
    evidence = settings.handedness_weight * det.score * (1.0 if det.label == "right" else -1.0)
    if size is not None and settings.forearm_weight:
        x = forearm_exit_x(det, size)
        if np.isfinite(x):
            evidence += settings.forearm_weight * float(np.clip(4.0 * x, -1.0, 1.0))
    return evidence


def _runs(assigned: list[dict[str, Detection]], settings: NamingSettings) -> list[tuple[str, list[int]]]:
    """(track name, its frames) of every run (module docstring, step 3)."""
    runs = []
    for side in SIDES:
        other = "left" if side == "right" else "right"
        current: list[int] = []
        for t, frame in enumerate(assigned):
            if side not in frame:
                continue
            det = frame[side]
            size = max(det.size_px, 1.0)
            if current:
                last = assigned[current[-1]][side]
                gap = t - current[-1]
                jump = np.linalg.norm(det.keypoints_2d[0] - last.keypoints_2d[0])
                crossing = other in frame and np.linalg.norm(det.keypoints_2d[0] - frame[other].keypoints_2d[0]) < (
                    settings.crossing_hand_sizes * max(size, frame[other].size_px)
                )
                if gap > settings.break_gap_frames or jump > (settings.break_hand_sizes + 0.5 * gap) * size or crossing:
                    runs.append((side, current))
                    current = []
            current.append(t)
        if current:
            runs.append((side, current))
    return runs


def name_runs(
    assigned: list[dict[str, Detection]], size: tuple[int, int] | None, settings: NamingSettings
) -> list[dict[str, Detection]]:
    """``assigned`` with every run named by its evidence (module docstring, step 3): runs
    sharing a frame get different names, and each connected group of such runs takes the
    naming with the larger summed evidence (ties keep the association's names)."""
    runs = _runs(assigned, settings)
    evidence = [sum(side_evidence(assigned[t][side], size, settings) for t in frames) for side, frames in runs]
    owner: dict[tuple[str, int], int] = {(side, t): k for k, (side, frames) in enumerate(runs) for t in frames}
    neighbours: list[set[int]] = [set() for _ in runs]
    for k, (side, frames) in enumerate(runs):
        other = "left" if side == "right" else "right"
        for t in frames:
            j = owner.get((other, t))
            if j is not None:
                neighbours[k].add(j)
                neighbours[j].add(k)
    # Runs sharing a frame always carry different names, so a group can only keep its names
    # or swap them all: it swaps when its evidence, each run's toward its own name, is negative.
    flip = [False] * len(runs)
    seen = [False] * len(runs)
    for start in range(len(runs)):
        if seen[start]:
            continue
        group, stack = [], [start]
        seen[start] = True
        while stack:
            k = stack.pop()
            group.append(k)
            for j in neighbours[k]:
                if not seen[j]:
                    seen[j] = True
                    stack.append(j)
        if sum(evidence[k] * (1.0 if runs[k][0] == "right" else -1.0) for k in group) < 0:
            for k in group:
                flip[k] = True
    out: list[dict[str, Detection]] = [{} for _ in assigned]
    for k, (side, frames) in enumerate(runs):
        name = ("left" if side == "right" else "right") if flip[k] else side
        for t in frames:
            out[t][name] = assigned[t][side]
    return out


def associate(
    frames: list[list[Detection]], size: tuple[int, int] | None, naming: NamingSettings
) -> list[dict[str, Detection]]:
    """Per frame, the detection of each hand (see the module docstring); ``size`` (width,
    height) of the images lets the naming use the forearm's side (None: it does not)."""
    n = len(frames)
    out: list[dict[str, Detection]] = [{} for _ in range(n)]
    if n == 0:
        return out
    seed = _seed(frames)
    seed_dets: dict[str, Detection] = {}
    for det in sorted(frames[seed], key=lambda d: -d.score):
        if det.label not in seed_dets:
            seed_dets[det.label] = det
    out[seed] = seed_dets
    for order in (range(seed + 1, n), range(seed - 1, -1, -1)):
        last = {s: (seed_dets[s].keypoints_2d[0] if s in seed_dets else None) for s in SIDES}
        for t in order:
            out[t] = _assign(frames[t], last)
            for side, det in out[t].items():
                last[side] = det.keypoints_2d[0]
    return name_runs(out, size, naming)


def jump_filter(wrist: np.ndarray, valid: np.ndarray, settings: JumpFilterSettings) -> np.ndarray:
    """``valid`` with the frames removed whose 3D wrist speed (m/frame, from the previous
    valid frame) exceeds max(``median_factor`` × median speed, ``floor_m_per_frame``)."""
    median_factor, floor_m = settings.median_factor, settings.floor_m_per_frame
    valid = np.asarray(valid, bool).copy()
    idx = np.flatnonzero(valid & np.isfinite(wrist).all(axis=1))
    if len(idx) < 3:
        return valid
    speed = np.linalg.norm(np.diff(wrist[idx], axis=0), axis=1) / np.diff(idx)
    limit = max(median_factor * float(np.median(speed)), floor_m)
    # v_t = ‖p_t − p_prev‖ per frame step; frame t goes when v_t > limit (A.1, as written:
    # the frame after an outlier, whose step back is as large, goes too).
    bad = np.concatenate([[False], speed > limit])
    valid[idx[bad]] = False
    return valid


def confirm_recovered(frames: list[list[Detection]], settings: ConfirmSettings) -> list[list[Detection]]:
    """The detections with those ``recovered`` ones dropped that are not consistent with
    their neighbours over time (a low threshold confirmed by the neighbours).

    Two detections at frames t ≠ t' (|t − t'| ≤ ``max_gap_frames``) are linked when their
    wrists lie within (``gate_hand_sizes`` + ``gate_per_frame`` · |t − t'|) hand sizes of each other
    and their sizes within ``max_size_ratio``; the links make chains. Every detection not
    marked ``recovered`` is kept; a recovered one is kept when its chain holds a confident
    detection or spans at least ``min_frames`` frames. On the kitchen clip every chain of
    recovered detections over 4 frames was on a real hand, the 1–2-frame ones on a pot
    handle, the floor mat or a tray (docs/path-b.md)."""
    max_gap_frames, gate, gate_per_frame = settings.max_gap_frames, settings.gate_hand_sizes, settings.gate_per_frame
    max_size_ratio, min_frames = settings.max_size_ratio, settings.min_frames
    nodes = [(t, i) for t, dets in enumerate(frames) for i in range(len(dets))]
    index = {node: k for k, node in enumerate(nodes)}
    parent = list(range(len(nodes)))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for (t, i), k in index.items():
        a = frames[t][i]
        for u in range(t + 1, min(len(frames), t + max_gap_frames + 1)):
            for j, b in enumerate(frames[u]):
                size = max(a.size_px, b.size_px, 1.0)
                ratio = max(a.size_px, 1.0) / max(b.size_px, 1.0)
                near = np.linalg.norm(a.keypoints_2d[0] - b.keypoints_2d[0]) <= (gate + gate_per_frame * (u - t)) * size
                if near and 1.0 / max_size_ratio <= ratio <= max_size_ratio:
                    parent[root(k)] = root(index[(u, j)])
    confident: set[int] = set()
    spans: dict[int, set[int]] = {}
    for (t, i), k in index.items():
        r = root(k)
        spans.setdefault(r, set()).add(t)
        if not frames[t][i].recovered:
            confident.add(r)
    keep = {r for r, ts in spans.items() if r in confident or len(ts) >= min_frames}
    return [
        [d for i, d in enumerate(dets) if not d.recovered or root(index[(t, i)]) in keep]
        for t, dets in enumerate(frames)
    ]
