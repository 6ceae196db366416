"""Temporal optimisation of one hand's keypoint track (App. A.1), DynHaMR's objective on
keypoints, in PyTorch:

    L = L_data + λ_smooth · L_smooth + λ_bio · L_bio  (+ a hinge keeping the wrist's depth
                                                        inside ``depth_range_m``)

over the camera-frame keypoints X ∈ R^{T×21×3}:

- L_data: confidence-weighted consistency with the per-frame estimates where there are
  any — the reprojection error π(K X) − u in pixels (÷ ``SIGMA_PX``), the wrist-relative
  shape against the estimator's (÷ ``SIGMA_SHAPE_M``, tight: estimators know a hand's shape
  far better than where it is) and the wrist against the per-frame lift (÷ ``SIGMA_3D_M``,
  loose: a lift's depth is its noisiest part);
- L_smooth: the acceleration X_{t+1} − 2 X_t + X_{t−1} of the wrist and every finger
  joint (÷ ``SIGMA_ACC_M``), which also carries the track across gaps;
- L_bio: every bone's length equal to its median over the sequence (÷ ``SIGMA_BONE_M``),
  and no finger joint bent past ``MAX_FLEXION_DEG`` (a hinge on the angle between
  consecutive bones).

Each term is a mean of squared normalised residuals, so the λ weigh comparable numbers.
L-BFGS minimises L from the per-frame lifts (linearly interpolated across gaps).

It runs on one thread (``torch.set_num_threads(1)`` for the call, as the ``hands`` rule
asks one core): the tensors are small (T × 21 × 3), and on a busy machine PyTorch's
intra-op threads wait on each other — on the 2 shared cores of the development machine a
900-frame track took 63 s with 2 threads, against ~3 s with one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ego2robot.errors import ShapeError
from ego2robot.settings import section

# Bones (parent, child) of the 21-keypoint hand and the consecutive-bone pairs whose angle
# is a finger joint's flexion.
BONES = (
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (0, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (0, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
)
JOINTS = tuple((a, b) for a in range(len(BONES)) for b in range(len(BONES)) if BONES[a][1] == BONES[b][0])


# The objective's noise scales and joint limit: properties of hands and of the estimators'
# errors, not knobs (params.yaml's hands.temporal holds the weights λ, the depth range and
# the iteration cap).
SIGMA_PX = 3.0  # reprojection residual scale, pixels
SIGMA_3D_M = 0.05  # wrist against the per-frame lift
SIGMA_SHAPE_M = 0.005  # wrist-relative shape against the estimator's
SIGMA_ACC_M = 0.003  # acceleration of the wrist and finger joints
SIGMA_BONE_M = 0.002  # bone length against its median over the sequence
MAX_FLEXION_DEG = 120.0  # a finger joint bent past this is penalised


@section("hands.temporal")
@dataclass
class TemporalSettings:
    """``hands.temporal`` in ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    lambda_smooth: float
    lambda_bio: float
    depth_range_m: tuple[float, float]
    max_iterations: int


def _interpolate(initial: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Fill the unobserved frames of a (T, 21, 3) track linearly (nearest at the ends)."""
    out = initial.copy()
    idx = np.flatnonzero(observed)
    for j in range(21):
        for c in range(3):
            out[:, j, c] = np.interp(np.arange(len(out)), idx, initial[idx, j, c])
    return out


def optimise_track(
    initial: np.ndarray, keypoints_2d: np.ndarray, confidence: np.ndarray, K: np.ndarray, settings: TemporalSettings
) -> np.ndarray:
    """The optimised (T, 21, 3) track of one hand (see the module docstring).

    ``initial`` (T, 21, 3) per-frame lifts in the camera frame and ``keypoints_2d`` (T, 21, 2)
    their detections, NaN where a frame has none; ``confidence`` (T,) or (T, 21) weights.
    """
    initial = np.asarray(initial, float)
    T = len(initial)
    if initial.shape != (T, 21, 3) or keypoints_2d.shape != (T, 21, 2):
        raise ShapeError("track", "(T, 21, 3) and (T, 21, 2)", initial.shape + keypoints_2d.shape)
    observed = np.isfinite(initial).all(axis=(1, 2))
    if observed.sum() < 2:
        return initial.copy()
    weight = np.broadcast_to(np.asarray(confidence, float).reshape(T, -1), (T, 21)).copy()
    weight[~observed] = 0.0
    weight[~np.isfinite(keypoints_2d).all(axis=2)] = 0.0
    s = settings
    X = torch.tensor(_interpolate(initial, observed), dtype=torch.float64, requires_grad=True)
    target_3d = torch.tensor(np.nan_to_num(initial), dtype=torch.float64)
    target_2d = torch.tensor(np.nan_to_num(keypoints_2d), dtype=torch.float64)
    w = torch.tensor(weight, dtype=torch.float64)
    Kt = torch.tensor(K, dtype=torch.float64)
    parent = torch.tensor([b[0] for b in BONES])
    child = torch.tensor([b[1] for b in BONES])
    bone_lengths = np.linalg.norm(initial[observed][:, child] - initial[observed][:, parent], axis=2)
    reference = torch.tensor(np.median(bone_lengths, axis=0), dtype=torch.float64)
    joint_a = torch.tensor([a for a, _ in JOINTS])
    joint_b = torch.tensor([b for _, b in JOINTS])
    cos_limit = float(np.cos(np.deg2rad(MAX_FLEXION_DEG)))
    near, far = s.depth_range_m
    w_sum = w.sum().clamp(min=1.0)

    def loss() -> torch.Tensor:
        z = X[..., 2].clamp(min=1e-3)
        u = Kt[0, 0] * X[..., 0] / z + Kt[0, 2]
        v = Kt[1, 1] * X[..., 1] / z + Kt[1, 2]
        reproj = ((u - target_2d[..., 0]) ** 2 + (v - target_2d[..., 1]) ** 2) / SIGMA_PX**2
        shape = (((X - X[:, :1]) - (target_3d - target_3d[:, :1])) ** 2).sum(-1) / SIGMA_SHAPE_M**2
        wrist = ((X[:, 0] - target_3d[:, 0]) ** 2).sum(-1) / SIGMA_3D_M**2
        data = (w * (reproj + shape)).sum() / w_sum + (w[:, 0] * wrist).sum() / w[:, 0].sum().clamp(min=1.0)
        acc = X[2:] - 2 * X[1:-1] + X[:-2]
        smooth = (acc**2).sum(-1).mean() / SIGMA_ACC_M**2 if T > 2 else X.sum() * 0
        bones = X.index_select(1, child) - X.index_select(1, parent)
        length = bones.norm(dim=-1)
        bio = ((length - reference) ** 2).mean() / SIGMA_BONE_M**2
        unit = bones / length.clamp(min=1e-6)[..., None]
        cosine = (unit.index_select(1, joint_a) * unit.index_select(1, joint_b)).sum(-1)
        bio = bio + (torch.relu(cos_limit - cosine) ** 2).mean() * 100.0
        depth = X[:, 0, 2]
        hinge = ((torch.relu(near - depth) + torch.relu(depth - far)) ** 2).mean() / 1e-4
        return data + s.lambda_smooth * smooth + s.lambda_bio * bio + hinge

    optimiser = torch.optim.LBFGS(
        [X],
        lr=1.0,
        max_iter=s.max_iterations,
        line_search_fn="strong_wolfe",
        tolerance_grad=1e-9,
        tolerance_change=1e-12,
    )

    def closure() -> torch.Tensor:
        optimiser.zero_grad()
        value = loss()
        value.backward()
        return value

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        optimiser.step(closure)
    finally:
        torch.set_num_threads(threads)
    return X.detach().numpy()
