"""App. A.1 filtering and association of per-frame detections into a left and a right track.

1. Mask filter: a detection whose projected keypoints fall outside the person mask for
   more than ``drop_fraction`` (80 %) of them is dropped (:func:`drop_outside_mask`).
2. Association (:func:`associate`): the seed frame is the one with the highest combined
   score (best left + best right detection by label); there each detection keeps its
   label. From the seed, frames are visited forward, then backward; every detection goes to
   the hand whose previous wrist (last assigned, image space) is nearest (ℓ2); when two
   detections compete for one hand the higher score wins and the other takes the other
   hand if that is still free. A hand not seen yet is matched by label.
3. Jump filter (:func:`jump_filter`): after association, frames whose 3D wrist speed
   exceeds max(4 × median speed, 0.003 m/frame) are removed.
"""

from __future__ import annotations

import numpy as np

from ego2robot.hands.detection import Detection

SIDES = ("left", "right")


def drop_outside_mask(detections: list[Detection], mask: np.ndarray, drop_fraction: float = 0.8) -> list[Detection]:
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


def _name_by_labels(out: list[dict[str, Detection]]) -> list[dict[str, Detection]]:
    """Swap the two tracks' names when most of a track's detector labels say the other
    hand: the seed frame's labels can be the wrong ones."""
    votes = {side: sum((d.label == side) - (d.label != side) for frame in out for s, d in frame.items() if s == side)
             for side in SIDES}  # fmt: skip
    if votes["left"] < 0 and votes["right"] <= 0 or votes["right"] < 0 and votes["left"] <= 0:
        return [{("right" if s == "left" else "left"): d for s, d in frame.items()} for frame in out]
    return out


def associate(frames: list[list[Detection]]) -> list[dict[str, Detection]]:
    """Per frame, the detection of each hand (see the module docstring)."""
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
    return _name_by_labels(out)


def jump_filter(wrist: np.ndarray, valid: np.ndarray, median_factor: float = 4.0, floor_m: float = 0.003) -> np.ndarray:
    """``valid`` with the frames removed whose 3D wrist speed (m/frame, from the previous
    valid frame) exceeds max(``median_factor`` × median speed, ``floor_m``)."""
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


def confirm_recovered(frames: list[list[Detection]], max_gap_frames: int = 5, gate: float = 1.0,
                      gate_per_frame: float = 0.5, max_size_ratio: float = 2.0,
                      min_frames: int = 5) -> list[list[Detection]]:  # fmt: skip
    """The detections with those ``recovered`` ones dropped that are not consistent with
    their neighbours over time (a low threshold confirmed by the neighbours).

    Two detections at frames t ≠ t' (|t − t'| ≤ ``max_gap_frames``) are linked when their
    wrists lie within (``gate`` + ``gate_per_frame`` · |t − t'|) hand sizes of each other
    and their sizes within ``max_size_ratio``; the links make chains. Every detection not
    marked ``recovered`` is kept; a recovered one is kept when its chain holds a confident
    detection or spans at least ``min_frames`` frames. On the kitchen clip every chain of
    recovered detections over 4 frames was on a real hand, the 1–2-frame ones on a pot
    handle, the floor mat or a tray (docs/path-b.md)."""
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
    return [[d for i, d in enumerate(dets) if not d.recovered or root(index[(t, i)]) in keep]
            for t, dets in enumerate(frames)]  # fmt: skip
