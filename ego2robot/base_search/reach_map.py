"""The per-morphology reachability map of the fast base search.

A boolean grid over TCP position voxels (edge ``voxel_size_m``, in the model's base frame)
× orientation cells: the approach axis (TCP x) binned to the nearest of ``orientation_bins``
near-uniform directions on the sphere (a Fibonacci lattice), times the jaw axis (TCP z)
binned by its angle about the approach in ``roll_bins`` sectors. A cell is marked when some
joint configuration within the limits puts the TCP there. Approach bins alone are not
enough: wrists with limited roll (most 6-DOF arms) reach every approach direction at a
point but only some jaw angles. It is built
once per morphology from ``joint_samples`` uniform samples by forward kinematics, then
dilated by one voxel so that the sampling's gaps do not hide reachable cells. The map only
ranks candidates; exact IK decides.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ego2robot.io.atomic import atomic_file
from ego2robot.io.episode import read_npz
from ego2robot.robots.registry import Robot


def _roll_references(directions: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each direction (the zero of its roll angle)."""
    helper = np.where(np.abs(directions[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    ref = np.cross(directions, helper)
    return ref / np.linalg.norm(ref, axis=1, keepdims=True)


def orientation_cell(approach: np.ndarray, jaw: np.ndarray, directions: np.ndarray, roll_bins: int) -> np.ndarray:
    """Cell index (direction bin × roll_bins + roll bin) of (..., 3) approach and jaw axes."""
    b = np.argmax(approach @ directions.T, axis=-1)
    d = directions[b]
    u = _roll_references(directions)[b]
    v = np.cross(d, u)
    roll = np.arctan2(np.sum(jaw * v, axis=-1), np.sum(jaw * u, axis=-1))
    r = np.floor((roll + np.pi) / (2 * np.pi) * roll_bins).astype(np.int64) % roll_bins
    return b * roll_bins + r


def fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) near-uniform unit vectors on the sphere."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass
class ReachMap:
    """occupancy[arm, x, y, z, cell] over voxels starting at ``origin`` (base frame, m)."""

    occupancy: np.ndarray
    origin: np.ndarray
    voxel: float
    directions: np.ndarray
    roll_bins: int

    def lookup(self, arm: int, points: np.ndarray, approach: np.ndarray, jaw: np.ndarray) -> np.ndarray:
        """Reachable? for (..., 3) base-frame TCP positions with approach and jaw axes."""
        index = np.floor((points - self.origin) / self.voxel).astype(np.int64)
        shape = np.array(self.occupancy.shape[1:4])
        inside = np.all((index >= 0) & (index < shape), axis=-1)
        index = np.clip(index, 0, shape - 1)
        cells = orientation_cell(approach, jaw, self.directions, self.roll_bins)
        hit = self.occupancy[arm, index[..., 0], index[..., 1], index[..., 2], cells]
        return hit & inside


def dilate_voxels(grid: np.ndarray) -> np.ndarray:
    """Mark every voxel within one step (the 3 × 3 × 3 neighbourhood) of a marked voxel, per
    orientation cell: the binary dilation of ``grid[x, y, z, cell]`` by a 3 × 3 × 3 × 1 box,
    nothing outside the grid. A box is the Minkowski sum of three 3-voxel segments, so the
    dilation is three 1-D ones (an OR with the neighbours along x, then y, then z); exactly
    ``scipy.ndimage.binary_dilation`` with that box, ~100× faster on a 10^7-cell map."""
    out = grid.copy()
    for axis in range(3):
        step = out.copy()
        front = [slice(None)] * out.ndim
        back = [slice(None)] * out.ndim
        front[axis], back[axis] = slice(1, None), slice(None, -1)
        step[tuple(front)] |= out[tuple(back)]
        step[tuple(back)] |= out[tuple(front)]
        out = step
    return out


def _tcp_poses(
    model: mujoco.MjModel, data: mujoco.MjData, qpos_index, site: int, qs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) positions and (N, 3, 3) rotations of ``site`` (world frame) for each row of
    ``qs`` written at ``qpos_index``, by MuJoCo's forward kinematics. The loop runs 10^5-10^6
    times per map, so the MjData arrays are bound once (each attribute access builds a new
    view) and a contiguous index is written as a slice."""
    qpos, site_xpos, site_xmat = data.qpos, data.site_xpos[site], data.site_xmat[site]
    index = np.asarray(qpos_index)
    if index.ndim == 1 and len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        index = slice(int(index[0]), int(index[0]) + len(index))
    points = np.empty((len(qs), 3))
    frames = np.empty((len(qs), 9))
    kinematics = mujoco.mj_kinematics
    for k in range(len(qs)):
        qpos[index] = qs[k]
        kinematics(model, data)
        points[k] = site_xpos
        frames[k] = site_xmat
    return points, frames.reshape(-1, 3, 3)


def build_reach_map(robot: Robot, voxel: float, bins: int, roll_bins: int, samples: int, seed: int) -> ReachMap:
    """Sample configurations and mark the (voxel, direction) cells their TCPs reach."""
    model = robot.model
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos()
    rng = np.random.default_rng(seed)
    directions = fibonacci_directions(bins)
    reach = float(robot.facts["reach_m"])
    mujoco.mj_kinematics(model, data)
    mounts = [data.xpos[model.body(f"{arm.prefix}base").id].copy() for arm in robot.arms]
    extent = reach * 1.05 + max(np.abs(m).max() for m in mounts)
    origin = np.full(3, -extent)
    cells = int(np.ceil(2 * extent / voxel))
    occupancy = np.zeros((len(robot.arms), cells, cells, cells, bins * roll_bins), dtype=bool)
    for a, arm in enumerate(robot.arms):
        lo = np.where(arm.continuous, -np.pi, arm.lower)
        hi = np.where(arm.continuous, np.pi, arm.upper)
        qs = rng.uniform(lo, hi, (samples, len(lo)))
        points, frames = _tcp_poses(model, data, arm.qpos, model.site(arm.tcp).id, qs)
        index = np.clip(np.floor((points - origin) / voxel).astype(np.int64), 0, cells - 1)
        cell = orientation_cell(frames[:, :, 0], frames[:, :, 2], directions, roll_bins)
        occupancy[a, index[:, 0], index[:, 1], index[:, 2], cell] = True
        occupancy[a] = dilate_voxels(occupancy[a])
    return ReachMap(occupancy, origin, voxel, directions, roll_bins)


def save_reach_map(reach_map: ReachMap, path: str | Path) -> None:
    with atomic_file(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(
            handle,
            occupancy=np.packbits(reach_map.occupancy, axis=-1),
            shape=np.array(reach_map.occupancy.shape),
            origin=reach_map.origin,
            voxel=np.float64(reach_map.voxel),
            directions=reach_map.directions,
            roll_bins=np.int64(reach_map.roll_bins),
        )


def load_reach_map(path: str | Path) -> ReachMap:
    data = read_npz(path)
    shape = tuple(int(s) for s in data["shape"])
    occupancy = np.unpackbits(data["occupancy"], axis=-1, count=shape[-1]).astype(bool).reshape(shape)
    return ReachMap(occupancy, data["origin"], float(data["voxel"]), data["directions"], int(data["roll_bins"]))
