"""Build a morphology's MJCF from its ``robots/<name>.yaml`` kinematics (primitives only).

Bodies: ``base`` → ``link1`` … ``link<n>`` (one hinge ``joint<i>`` each, origin and axis
from the YAML) → ``gripper`` at the flange → ``finger_left`` / ``finger_right`` (slide
joints along the jaw axis). Each link is drawn as a capsule from its joint to the next
joint (or the flange) plus a joint housing, in the robot's colours; the capsules (slightly
thinner) are also the collision geoms. Two-arm models prefix every name with ``left/`` and
``right/``.

The ``tcp`` site sits at the midpoint between the jaw pads, ``tcp_offset_m`` along the
flange's approach axis (z), with axes x = approach, y = jaw-plane normal, z = jaw travel —
the frame of the retargeted grasp (Eq. 3). Each finger joint's value is half the opening:
its pad's inner face lies that far from the TCP along z, so the pad-to-pad gap equals the
commanded width over the whole stroke.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ego2robot.robots.kinematics import dh_to_joints, origin_matrix

PAD_THICKNESS = 0.008  # m, along the jaw travel
PAD_LENGTH = 0.04  # m, along the approach
PALM_HEIGHT = 0.03  # m, along the approach
VISUAL_GROUP = 2
COLLISION_GROUP = 3


def _vec(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(v, dtype=float).ravel())


def _quat(R: np.ndarray) -> str:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return _vec([w, x, y, z])


def joint_origins(
    spec: dict[str, Any],
) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple[float, float]], np.ndarray]:
    """Per joint: origin transform, axis, limits (rad); then the flange transform."""
    kin = spec["kinematics"]
    if "dh" in kin:
        dh = kin["dh"]
        rows = [[a, d, np.deg2rad(alpha), np.deg2rad(theta0)] for a, d, alpha, theta0 in dh["rows"]]
        origins, flange = dh_to_joints(rows, dh["convention"])
        axes = [np.array([0.0, 0.0, 1.0])] * len(origins)
        limits = [tuple(np.deg2rad(r)) for r in kin["range_deg"]]
    else:
        origins = [origin_matrix(j["xyz"], j.get("rpy", [0, 0, 0])) for j in kin["joints"]]
        axes = [np.asarray(j["axis"], float) / np.linalg.norm(j["axis"]) for j in kin["joints"]]
        limits = [tuple(np.deg2rad(j["range_deg"])) for j in kin["joints"]]
        flange = np.eye(4)
    extra = kin.get("flange", {})
    flange = flange @ origin_matrix(extra.get("xyz", [0, 0, 0]), extra.get("rpy", [0, 0, 0]))
    return origins, axes, limits, flange


def _capsule(a, b, radius, rgba, name: str, collide: bool, drawn: bool = True) -> str:
    if np.linalg.norm(np.asarray(b) - np.asarray(a)) < 1e-6:
        return ""
    visual = (
        f'<geom name="{name}" type="capsule" fromto="{_vec([*a, *b])}" size="{radius:.4g}" '
        f'rgba="{_vec(rgba)}" group="{VISUAL_GROUP}" contype="0" conaffinity="0"/>'
        if drawn
        else ""
    )
    if not collide:
        return visual
    return visual + (
        f'<geom name="{name}_collision" type="capsule" fromto="{_vec([*a, *b])}" size="{0.8 * radius:.4g}" '
        f'group="{COLLISION_GROUP}" contype="1" conaffinity="1" rgba="0 0 0 0"/>'
    )


def _housing(axis, radius, rgba, name: str) -> str:
    half = 0.9 * radius
    a, b = -half * axis, half * axis
    return (
        f'<geom name="{name}" type="cylinder" fromto="{_vec([*a, *b])}" size="{1.2 * radius:.4g}" '
        f'rgba="{_vec(rgba)}" group="{VISUAL_GROUP}" contype="0" conaffinity="0"/>'
    )


def _gripper(spec: dict[str, Any], p: str, drawn: bool = True) -> str:
    g = spec["gripper"]
    lo, hi = (s / 1000.0 for s in g["stroke_mm"])
    offset = float(g["tcp_offset_m"])
    jaw = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0])}[g.get("jaw_axis", "y")]
    normal = np.cross(jaw, [0, 0, 1.0])  # completes (normal, jaw, approach)
    rgba = spec["visual"]["colors"]["gripper"] + [1]
    pad_rgba = spec["visual"]["colors"].get("pads", [0.15, 0.15, 0.15]) + [1]
    # TCP axes in the flange frame: x = approach (flange z), z = jaw travel, y = z × x.
    R_tcp = np.stack([[0, 0, 1.0], np.cross(jaw, [0, 0, 1.0]), jaw], axis=1)
    palm_half = 0.5 * np.abs(jaw * (hi + 2 * PAD_THICKNESS + 0.01) + normal * 0.045 + np.array([0, 0, PALM_HEIGHT]))
    palm = (
        (
            f'<geom name="{p}palm" type="box" pos="0 0 {PALM_HEIGHT / 2:.4g}" size="{_vec(palm_half)}" '
            f'rgba="{_vec(rgba)}" group="{VISUAL_GROUP}" contype="0" conaffinity="0"/>'
            if drawn
            else ""
        )
        + f'<geom name="{p}palm_collision" type="box" pos="0 0 {PALM_HEIGHT / 2:.4g}" size="{_vec(0.9 * palm_half)}" '
        f'group="{COLLISION_GROUP}" contype="1" conaffinity="1" rgba="0 0 0 0"/>'
    )
    fingers = []
    tip = offset + PAD_LENGTH / 2
    length = tip - PALM_HEIGHT
    for side, sign in (("left", 1.0), ("right", -1.0)):
        # The pad's inner face is at the joint value (half the opening); the finger sits 1 mm behind it.
        centre = sign * jaw * (PAD_THICKNESS / 2 + 0.001) + np.array([0, 0, PALM_HEIGHT + length / 2])
        half = np.abs(jaw * PAD_THICKNESS / 2 + normal * 0.011 + np.array([0, 0, length / 2]))
        pad_centre = sign * jaw * (PAD_THICKNESS / 2) + np.array([0, 0, offset])
        pad_half = np.abs(jaw * (PAD_THICKNESS / 2) + normal * 0.0115 + np.array([0, 0, PAD_LENGTH / 2]))
        finger = (
            f'<geom name="{p}finger_{side}" type="box" pos="{_vec(centre)}" size="{_vec(half)}" rgba="{_vec(rgba)}" '
            f'group="{VISUAL_GROUP}" contype="0" conaffinity="0"/>'
        )
        # Without primitives (mesh models) the pad stays as the geom the stroke is measured
        # on, hidden with the collision geoms.
        pad_look = (
            f'rgba="{_vec(pad_rgba)}" group="{VISUAL_GROUP}"' if drawn else f'rgba="0 0 0 0" group="{COLLISION_GROUP}"'
        )
        fingers.append(
            f'<body name="{p}finger_{side}" pos="0 0 0">'
            f'<joint name="{p}finger_{side}" type="slide" axis="{_vec(sign * jaw)}" range="{lo / 2:.6g} {hi / 2:.6g}"/>'
            + (finger if drawn else "")
            + f'<geom name="{p}pad_{side}" type="box" pos="{_vec(pad_centre)}" size="{_vec(pad_half)}" {pad_look} '
            f'contype="0" conaffinity="0"/>'
            f"</body>"
        )
    site = f'<site name="{p}tcp" pos="0 0 {offset:.6g}" quat="{_quat(R_tcp)}" size="0.006" group="4" rgba="1 0 0 1"/>'
    return palm + "".join(fingers) + site


def _arm(spec: dict[str, Any], p: str, base_pos, base_quat, drawn: bool = True) -> str:
    origins, axes, limits, flange = joint_origins(spec)
    colors = spec["visual"]["colors"]
    link_rgba = colors["link"] + [1]
    joint_rgba = colors.get("joint", colors["link"]) + [1]
    radii = spec["visual"]["link_radius_m"]
    radii = radii if isinstance(radii, list) else [radii] * len(origins)
    continuous = set(spec["kinematics"].get("continuous", []))
    base_r = 1.3 * radii[0]
    xml = [f'<body name="{p}base" pos="{_vec(base_pos)}" quat="{base_quat}">']
    if drawn:
        xml.append(
            f'<geom name="{p}base" type="cylinder" fromto="0 0 0 0 0 {max(0.02, origins[0][2, 3] * 0.5):.4g}" size="{base_r:.4g}" '
            f'rgba="{_vec(colors.get("base", colors["link"]) + [1])}" group="{VISUAL_GROUP}" contype="0" conaffinity="0"/>'
        )
    for i, (T, axis, (lo, hi)) in enumerate(zip(origins, axes, limits), start=1):
        nxt = origins[i][:3, 3] if i < len(origins) else flange[:3, 3]
        if i == 1 and drawn:  # the base pedestal up to the first joint
            xml.append(
                _capsule([0, 0, 0], T[:3, 3], radii[0], colors.get("base", colors["link"]) + [1], f"{p}pedestal", False)
            )
        limited = "" if i - 1 in continuous else f' range="{lo:.6g} {hi:.6g}"'
        xml.append(f'<body name="{p}link{i}" pos="{_vec(T[:3, 3])}" quat="{_quat(T[:3, :3])}">')
        xml.append(
            f'<joint name="{p}joint{i}" axis="{_vec(axis)}"{limited} limited="{"false" if i - 1 in continuous else "true"}"/>'
        )
        if drawn:
            xml.append(_housing(axis, radii[i - 1], joint_rgba, f"{p}housing{i}"))
        xml.append(_capsule([0, 0, 0], nxt, radii[i - 1], link_rgba, f"{p}link{i}", True, drawn))
    xml.append(f'<body name="{p}gripper" pos="{_vec(flange[:3, 3])}" quat="{_quat(flange[:3, :3])}">')
    xml.append(_gripper(spec, p, drawn))
    xml.append("</body>" * (len(origins) + 2))
    return "".join(xml)


def _excludes(p: str, n: int) -> str:
    """Skip contacts between bodies fewer than three links apart (they share a joint)."""
    chain = [f"{p}base"] + [f"{p}link{i}" for i in range(1, n + 1)] + [f"{p}gripper"]
    pairs = [(chain[i], chain[j]) for i in range(len(chain)) for j in range(i + 2, min(i + 3, len(chain)))]
    pairs += [(f"{p}finger_left", f"{p}finger_right"), (chain[-2], f"{p}finger_left"), (chain[-2], f"{p}finger_right")]
    return "".join(f'<exclude body1="{a}" body2="{b}"/>' for a, b in pairs)


def build_mjcf(spec: dict[str, Any], visual: str = "primitives") -> str:
    """MJCF text for the morphology described by ``spec`` (a parsed ``robots/<name>.yaml``).

    ``visual="none"``: no visual geoms (the mesh models of :mod:`.meshes` add theirs); the
    collision geoms, joints, ``tcp`` and the (hidden) pads are the same."""
    n = len(joint_origins(spec)[0])
    drawn = visual == "primitives"
    if spec["arms"] == 1:
        bodies = _arm(spec, "", [0, 0, 0], "1 0 0 0", drawn)
        excludes = _excludes("", n)
    else:
        bodies, excludes = "", ""
        for side, mount in spec["arm_mounts"].items():
            R = Rotation.from_euler("xyz", mount.get("rpy", [0, 0, 0])).as_matrix()
            bodies += _arm(spec, f"{side}/", mount["xyz"], _quat(R), drawn)
            excludes += _excludes(f"{side}/", n)
    return f"""<mujoco model="{spec["name"]}">
  <!-- Generated by ego2robot.robots.mjcf from robots/{spec["name"]}.yaml ({spec["kinematics_source"]}); do not edit. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <worldbody>
    <light name="key" pos="0.5 -0.8 2.0" dir="-0.3 0.5 -1" diffuse="0.7 0.7 0.7" castshadow="false"/>
    {bodies}
  </worldbody>
  <contact>{excludes}</contact>
</mujoco>
"""


def write_mjcf(spec: dict[str, Any], robots_dir: Path) -> Path:
    """Write ``robots/mjcf/<name>.xml`` for ``spec``."""
    path = robots_dir / "mjcf" / f"{spec['name']}.xml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_mjcf(spec))
    return path
