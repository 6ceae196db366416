"""The paper's candidate bases (App. A.4), generated in the camera frame and stored in the world.

Reference frame: the camera of the first frame where the arm's trajectory is valid — the
view in which the person starts the task, as the paper places bases relative to the camera.
In that camera frame (OpenCV axes) the candidate position is

    p = r · (s · lateral, −vertical, forward)     (x right, y down, z along the optical axis)

with s = +1 for the right arm and −1 for the left, r the robot's reach, and the paper's
7 × 7 × 5 offsets. The candidate orientation starts from the upright base implied by the
camera pitch — base x along the camera's horizontal forward, base z along the world up as
seen by a camera pitched down by ``pitch`` — then turns by ``yaw`` about its z and ``roll``
about its x: 3 × 5 × 3 = 45 orientations, 11,025 candidates per arm.

Pruning (documented counts in base.json): a candidate is discarded when its base is closer
than 0.20 m to the camera, or when any valid trajectory point lies beyond 0.9 r from the
base or within 0.08 m of it. Two-arm models (one base for both arms) take lateral offsets
of both signs plus zero, centred between the arms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ego2robot.settings import section


@section("base_search.reach_map")
@dataclass
class ReachMapSettings:
    """``base_search.reach_map`` (:func:`ego2robot.base_search.reach_map.build_reach_map`)."""

    voxel_size_m: float
    orientation_bins: int
    roll_bins: int
    joint_samples: int
    seed: int


@section("base_search")
@dataclass
class BaseSearchSettings:
    """The ``base_search`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    method: str  # fast | exhaustive
    max_keyframes: int
    lateral_reach_fractions: list[float]
    forward_reach_fractions: list[float]
    vertical_reach_fractions: list[float]
    pitch_deg: list[float]
    yaw_deg: list[float]
    roll_deg: list[float]
    min_camera_distance_m: float
    max_reach_fraction: float
    min_base_distance_m: float
    score_weight: float
    target_rho: float
    ik_iterations: int
    ik_threshold: float
    top_k: int
    reach_map: ReachMapSettings


def base_search_settings(bs: dict[str, Any] | BaseSearchSettings) -> BaseSearchSettings:
    """``bs`` (the ``base_search`` section) typed; a typed one as it is."""
    return bs if isinstance(bs, BaseSearchSettings) else BaseSearchSettings.from_params(bs)


@dataclass
class Candidates:
    """Candidate bases of one arm (N of them)."""

    T_world_base: np.ndarray  # (N, 4, 4)
    position_index: np.ndarray  # (N,) index of the position in the grid
    generated: int
    pruned_camera: int
    pruned_reach: int

    @property
    def count(self) -> int:
        return len(self.T_world_base)


def upright_rotation(pitch: float) -> np.ndarray:
    """R_cam_base of an upright base seen by a camera pitched down by ``pitch`` (rad)."""
    forward = np.array([0.0, -np.sin(pitch), np.cos(pitch)])
    up = np.array([0.0, -np.cos(pitch), -np.sin(pitch)])
    return np.stack([forward, np.cross(up, forward), up], axis=1)


def orientations(params: BaseSearchSettings) -> np.ndarray:
    """(45, 3, 3) candidate R_cam_base from the pitch × yaw × roll lists."""
    out = []
    for pitch in params.pitch_deg:
        for yaw in params.yaw_deg:
            for roll in params.roll_deg:
                turn = Rotation.from_euler("ZX", [yaw, roll], degrees=True).as_matrix()
                out.append(upright_rotation(np.deg2rad(pitch)) @ turn)
    return np.array(out)


def positions(params: BaseSearchSettings, reach: float, side: str | None) -> np.ndarray:
    """(P, 3) candidate base positions in the camera frame; ``side`` None = two-arm model."""
    lateral = np.asarray(params.lateral_reach_fractions, float)
    if side is None:
        lateral = np.concatenate([-lateral[::-1], [0.0], lateral])
    else:
        lateral = lateral * (1.0 if side == "right" else -1.0)
    out = [
        reach * np.array([x, -v, f])
        for x in lateral
        for f in params.forward_reach_fractions
        for v in params.vertical_reach_fractions
    ]
    return np.array(out)


def candidate_bases(
    params: BaseSearchSettings,
    reach: float,
    side: str | None,
    T_world_cam_ref: np.ndarray,
    trajectory_world: np.ndarray,
    slack: float = 0.0,
) -> Candidates:
    """The pruned candidates of one arm; ``trajectory_world`` is (T, 3) valid TCP positions.

    ``slack`` (two-arm models: the arms' mount offset from the model origin) widens the
    far-distance rule and drops the near one, which only applies to a single arm's base."""
    pos_cam = positions(params, reach, side)
    rots_cam = orientations(params)
    generated = len(pos_cam) * len(rots_cam)
    far_enough = np.linalg.norm(pos_cam, axis=1) >= params.min_camera_distance_m
    pos_world = pos_cam @ T_world_cam_ref[:3, :3].T + T_world_cam_ref[:3, 3]
    distances = np.linalg.norm(trajectory_world[None, :, :] - pos_world[:, None, :], axis=2)
    in_reach = distances.max(axis=1) <= params.max_reach_fraction * reach + slack
    if slack == 0.0:
        in_reach &= distances.min(axis=1) >= params.min_base_distance_m
    keep = np.flatnonzero(far_enough & in_reach)
    T = np.tile(np.eye(4), (len(keep) * len(rots_cam), 1, 1))
    R_world = np.einsum("ij,njk->nik", T_world_cam_ref[:3, :3], rots_cam)
    T[:, :3, :3] = np.tile(R_world, (len(keep), 1, 1))
    T[:, :3, 3] = np.repeat(pos_world[keep], len(rots_cam), axis=0)
    return Candidates(
        T_world_base=T,
        position_index=np.repeat(keep, len(rots_cam)),
        generated=generated,
        pruned_camera=int((~far_enough).sum()) * len(rots_cam),
        pruned_reach=int((far_enough & ~in_reach).sum()) * len(rots_cam),
    )
