"""Joint origins from Denavit–Hartenberg tables.

A robot's kinematics is a chain of joints, each with an origin (xyz, rpy) relative to the
previous joint's frame and an axis in its own frame — the URDF convention, which MJCF
shares. DH tables convert to that form with the joint axis along the local z:

- classic (standard) DH, row (a, d, α, θ₀): T_i = Rz(θ) Tz(d) Tx(a) Rx(α). The joint
  rotates about z of frame i−1, so joint i's origin is frame i−1 and each link's fixed part
  Tz(d) Tx(a) Rx(α) is the *next* joint's origin.
- modified (Craig) DH, row (a, d, α, θ₀): T_i = Rx(α) Tx(a) Rz(θ) Tz(d). The fixed part
  Rx(α) Tx(a) precedes the joint, so it is joint i's own origin, and Tz(d) is folded into it.

θ₀ is an offset added to the joint value; it is applied as a fixed rotation about z in
the joint's origin so that q = 0 of the model equals θ = θ₀ of the table.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def _rx(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", a).as_matrix()
    return T


def _rz(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", a).as_matrix()
    return T


def _translate(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def origin_matrix(xyz, rpy) -> np.ndarray:
    """The 4×4 transform of a URDF-style origin."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def dh_to_joints(rows: list[list[float]], convention: str) -> tuple[list[np.ndarray], np.ndarray]:
    """Joint origin transforms (one per row, relative to the previous joint frame) and the
    flange transform (relative to the last joint frame) of a DH table in metres/radians."""
    origins: list[np.ndarray] = []
    if convention == "modified":
        for a, d, alpha, theta0 in rows:
            origins.append(_rx(alpha) @ _translate(x=a) @ _rz(theta0) @ _translate(z=d))
        return origins, np.eye(4)
    if convention == "standard":
        pending = np.eye(4)
        for a, d, alpha, theta0 in rows:
            origins.append(pending @ _rz(theta0))
            pending = _translate(z=d) @ _translate(x=a) @ _rx(alpha)
        return origins, pending
    raise ValueError(f"DH convention must be 'standard' or 'modified', got {convention!r}")
