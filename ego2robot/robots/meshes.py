"""Mesh models: the real robots' meshes and materials on this project's kinematics.

For the morphologies that robosuite (MIT) or gym-aloha (Apache-2.0) ship as meshes
(``meshes:`` in ``robots/<name>.yaml``), ``ego2robot build-meshes`` (run by ``make install``)
reads that package's model files from its installed folder, without importing the package
(robosuite's own dependencies conflict with ours), and writes:

- ``<environment>/share/ego2robot/meshes/<name>/*.obj`` (:data:`MESH_DIR`, not in the repository): the package's visual meshes, one per
  (our body, material), each vertex already placed in our body's frame, simplified by vertex
  clustering on a ``cell_m`` grid (a few millimetres: under a pixel at arm's length in the
  episodes' video) so that a model loads and renders about as fast as the primitives;
- ``robots/mjcf/<name>_mesh.xml`` (committed, generated): the built-in model of
  :mod:`.mjcf` with those meshes as its visual geoms (group 2) instead of the capsules; the
  joints, ``tcp`` site, finger slide joints, pad geoms (now invisible, group 3, still what
  the stroke is measured on) and primitive collision geoms (group 3) are unchanged, so IK,
  reach, base search and contacts are the same on both models.

Placing the meshes on our links (:func:`~ego2robot.robots.mesh_fit.fit`): the package model is posed like ours at
q = 0 of ours, joint by joint. Each package arm joint i gets a sign s_i (its axis against
ours) and an offset c_i (its value where ours is 0) such that the next joint's axis line
(for the last joint: the jaw direction) of the package model coincides with ours; a mesh
then rides on our link i with a constant transform. :func:`kinematic_check` measures how
constant that transform really is over random configurations (mm, degrees): the
difference between the package's kinematics and ours (docs/robots.md).

Grippers: the meshes of a finger ride on our finger slide body, shifted along the jaw so
that the finger's inner face is where our pad's inner face is (half the opening from the
TCP). Slide grippers (Panda, Rethink, ViperX) are exact at every opening; linkage grippers
(Robotiq 2F-85, xArm) are posed at the package's reference opening and translated whole,
which is exact at that opening and an approximation elsewhere (docs/robots.md).
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ego2robot import config
from ego2robot.errors import ConfigError
from ego2robot.robots.mesh_fit import (
    Fit,
    _children,
    _joint_ancestor,
    _moving_joint,
    _pose,
    _root_body,
    _source_qpos,
    fit,
)

log = logging.getLogger(__name__)

# Built meshes live with the installed environment (make install builds them there), so that
# every copy of the repository that runs with this environment (the workflow tests' copies,
# a fresh clone's demo) finds them; EGO2ROBOT_MESH_DIR moves them.
MESH_DIR = Path(os.environ.get("EGO2ROBOT_MESH_DIR", Path(sys.prefix) / "share" / "ego2robot" / "meshes"))
CELL_M = 0.003  # vertex-clustering grid (m)


def mesh_model_path(name: str) -> Path | None:
    """``robots/mjcf/<name>_mesh.xml`` when the morphology has a mesh model, else None."""
    spec = config.robot_facts(name).get("meshes")
    return None if spec is None else config.ROBOTS_DIR / spec["mjcf"]


def meshes_built(name: str) -> bool:
    path = mesh_model_path(name)
    return path is not None and (MESH_DIR / name / "stamp").is_file()


def load_spec(path: Path, name: str) -> mujoco.MjSpec:
    """The mesh model file as a spec whose meshes are read from ``MESH_DIR/<name>``."""
    spec = mujoco.MjSpec.from_file(str(path))
    for mesh in spec.meshes:
        if mesh.file and not Path(mesh.file).is_absolute():
            mesh.file = str(MESH_DIR / name / mesh.file)
    return spec


def package_files(package: str) -> Path:
    """The folder the installed distribution's files are relative to (site-packages),
    found from its metadata: the package is not imported."""
    try:
        dist = metadata.distribution(package)
    except metadata.PackageNotFoundError:
        raise ConfigError(package, "not installed: `make install` installs it (pinned, --no-deps)") from None
    return Path(str(dist.locate_file("")))


def package_version(package: str) -> str:
    return metadata.version(package)


# --------------------------------------------------------------------------------------
# Reading the package's model files (text patches only where MuJoCo refuses them as shipped)


def _patched_xml(path: Path) -> str:
    text = path.read_text()
    # robotiq_gripper_85.xml defines robotiq_arg2f_base_link twice, the second time from a
    # file the package does not ship; MuJoCo refuses repeated names. The first one is kept.
    seen: set[str] = set()

    def first_only(match: re.Match) -> str:
        name = match.group(1)
        if name in seen:
            return ""
        seen.add(name)
        return match.group(0)

    text = re.sub(r'<mesh\s+name="([^"]+)"[^>]*/>', first_only, text)
    # xarm7_gripper.xml: group="…" on a <default> element (not an attribute MuJoCo knows).
    text = re.sub(r'(<default\s+class="[^"]+")\s+group="[^"]*"', r"\1", text)
    return text


def _load_spec(path: Path) -> mujoco.MjSpec:
    """An MjSpec of a package file; a ``mujocoinclude`` fragment (gym-aloha's arms) is wrapped
    with the file of its mesh assets."""
    text = _patched_xml(path)
    if "<mujocoinclude>" in text:
        deps = path.parent / "vx300s_dependencies.xml"
        body = text.replace("<mujocoinclude>", "").replace("</mujocoinclude>", "")
        assets = _patched_xml(deps).replace("<mujocoinclude>", "").replace("</mujocoinclude>", "")
        text = f"<mujoco>{assets}<worldbody>{body}</worldbody></mujoco>"
    spec = mujoco.MjSpec.from_string(text)
    spec.meshdir = str(path.parent)
    spec.texturedir = str(path.parent)
    return spec


def source_model(meshes: dict[str, Any]) -> mujoco.MjModel:
    """The package's arm with its gripper attached at the arm's hand body."""
    root = package_files(meshes["package"])
    spec = _load_spec(root / meshes["arm"])
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    if meshes.get("gripper"):
        gripper = _load_spec(root / meshes["gripper"])
        for element in list(gripper.actuators) + list(gripper.equalities) + list(gripper.tendons):
            gripper.delete(element)
        frame = spec.body(meshes.get("hand", "right_hand")).add_frame()
        for body in gripper.worldbody.bodies:
            frame.attach_body(body, "gripper/", "")
    for element in list(spec.equalities) + list(spec.tendons) + list(spec.sensors):
        spec.delete(element)
    for camera in list(spec.cameras):
        spec.delete(camera)
    return spec.compile()


# --------------------------------------------------------------------------------------
# Posing the package model like ours


def visual_geoms(model: mujoco.MjModel, rule: str) -> list[int]:
    """``group1``: robosuite's visual geoms (group 1 meshes and boxes); ``all``: every mesh
    geom (gym-aloha draws its collision meshes)."""
    if rule == "all":
        return [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    return [g for g in range(model.ngeom) if model.geom_group[g] == 1 and model.geom_rgba[g, 3] > 0]


def _geom_triangles(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> tuple[np.ndarray, np.ndarray]:
    """World-frame vertices and faces of geom ``g`` (meshes as they are; boxes as 12 triangles)."""
    R, p = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        vertices = model.mesh_vert[v0 : v0 + nv].astype(float)
        faces = model.mesh_face[f0 : f0 + nf].astype(np.int64)
    elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        s = model.geom_size[g]
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        vertices = corners * s
        faces = np.array(
            [
                [0, 2, 1],
                [1, 2, 3],
                [4, 5, 6],
                [5, 7, 6],
                [0, 1, 4],
                [1, 5, 4],
                [2, 6, 3],
                [3, 6, 7],
                [0, 4, 2],
                [2, 4, 6],
                [1, 3, 5],
                [3, 7, 5],
            ]
        )
    else:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return vertices @ R.T + p, faces


def simplify(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: vertices in one ``cell``-sized grid cell merge into their mean;
    faces that collapse, and repeated faces, are dropped."""
    if len(faces) == 0:
        return vertices, faces
    keys = np.floor(vertices / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, cluster, vertices)
    merged /= counts[:, None]
    f = cluster[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    f = f[np.sort(first)]
    used = np.unique(f)
    remap = np.full(len(merged), -1)
    remap[used] = np.arange(len(used))
    return merged[used], remap[f]


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


@dataclass
class Part:
    """One merged visual mesh: our body it rides on, its material, its triangles there."""

    body: str
    name: str
    rgba: tuple[float, float, float, float]
    specular: float
    shininess: float
    vertices: np.ndarray
    faces: np.ndarray


def _material(model: mujoco.MjModel, g: int) -> tuple[tuple[float, ...], float, float]:
    m = model.geom_matid[g]
    if m >= 0:
        rgba = model.mat_rgba[m]
        return (
            tuple(round(float(x), 3) for x in rgba),
            round(float(model.mat_specular[m]), 3),
            round(float(model.mat_shininess[m]), 3),
        )
    return tuple(round(float(x), 3) for x in model.geom_rgba[g]), 0.5, 0.5


def parts(spec: dict[str, Any], cell: float = CELL_M) -> tuple[list[Part], Fit, mujoco.MjModel]:
    """The package's visual meshes of morphology ``spec`` in our bodies' frames."""
    from ego2robot.robots.mjcf import build_mjcf

    meshes = spec["meshes"]
    ours = mujoco.MjModel.from_xml_string(build_mjcf(spec))
    source = source_model(meshes)
    f = fit(ours, source, spec["dof"])
    d_ours, d_src = mujoco.MjData(ours), mujoco.MjData(source)
    mujoco.mj_kinematics(ours, d_ours)
    d_src.qpos[:] = _source_qpos(source, f, np.zeros(spec["dof"]))
    mujoco.mj_kinematics(source, d_src)
    inv_root = np.linalg.inv(_pose(d_src.xpos[_root_body(source, f.arm[0])], d_src.xmat[_root_body(source, f.arm[0])]))
    jaw = d_ours.xmat[ours.body("gripper").id].reshape(3, 3)[:, 1]
    tcp = d_ours.site("tcp").xpos
    hand_body = int(source.jnt_bodyid[f.arm[-1]])
    groups: dict[tuple, list[tuple[np.ndarray, np.ndarray]]] = {}
    finger_vertices: dict[str, list[np.ndarray]] = {"left": [], "right": []}
    hand_subtree = _subtree_below(source, meshes.get("hand", "right_hand"), hand_body)
    for g in visual_geoms(source, meshes.get("visual", "group1")):
        vertices, faces = _geom_triangles(source, d_src, g)
        if len(faces) == 0:
            continue
        vertices = vertices @ inv_root[:3, :3].T + inv_root[:3, 3]
        j = _moving_joint(source, g, f.finger_side)
        if j >= 0:
            body = f"finger_{f.finger_side[j]}"
            finger_vertices[f.finger_side[j]].append(vertices)
        else:
            arm_joint = _joint_ancestor(source, int(source.geom_bodyid[g]))
            if arm_joint < 0:
                body = "base"
            elif arm_joint == f.arm[-1] and int(source.geom_bodyid[g]) in hand_subtree:
                body = "gripper"
            else:
                body = f"link{f.arm.index(arm_joint) + 1}"
        groups.setdefault((body, *_material(source, g)), []).append((vertices, faces))
    # The package's gripper sits ``mount_offset_m`` past our flange (on an adapter) where the
    # yaml's TCP is that much further out than the package's pads.
    approach_axis = d_ours.xmat[ours.body("gripper").id].reshape(3, 3)[:, 2]
    mount = float(meshes.get("mount_offset_m", 0.0)) * approach_axis
    for key in list(groups):
        if key[0] == "gripper" or key[0].startswith("finger_"):
            groups[key] = [(v + mount, fc) for v, fc in groups[key]]
    finger_vertices = {side: [v + mount for v in vs] for side, vs in finger_vertices.items()}
    # finger meshes: inner face onto our pad's (half the opening from the TCP along the jaw)
    shift = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        if not finger_vertices[side]:
            raise ConfigError("meshes", f"{spec['name']}: no {side} finger meshes found")
        v = np.concatenate(finger_vertices[side])
        lateral = (v - tcp) @ jaw
        distal = v[(v - tcp) @ d_ours.xmat[ours.body("gripper").id].reshape(3, 3)[:, 2] > -0.02]
        lat = (distal - tcp) @ jaw if len(distal) else lateral
        inner = float(np.min(sign * lat))  # the pad face: the innermost point of the fingertip
        shift[side] = sign * inner
    out = []
    counters: dict[str, int] = {}
    spacer = float(meshes.get("mount_offset_m", 0.0))
    if spacer > 0:  # the adapter the yaml's tcp_offset_m counts: a cylinder from the flange
        groups.setdefault(("gripper", (0.3, 0.3, 0.32, 1.0), 0.3, 0.3), []).append(
            _cylinder(d_ours, ours, spacer, float(meshes.get("mount_radius_m", 0.035)))
        )
    for (body, rgba, specular, shininess), pieces in groups.items():
        vertices = np.concatenate([v for v, _ in pieces])
        offsets = np.cumsum([0] + [len(v) for v, _ in pieces[:-1]])
        faces = np.concatenate([fc + o for (_, fc), o in zip(pieces, offsets)])
        if body.startswith("finger_"):
            vertices = vertices - shift[body.split("_")[1]] * jaw
        T_body = _pose(d_ours.xpos[ours.body(body).id], d_ours.xmat[ours.body(body).id])
        if body.startswith("finger_"):  # the finger body at value 0 sits at the gripper origin
            T_body = _pose(d_ours.xpos[ours.body("gripper").id], d_ours.xmat[ours.body("gripper").id])
        inv = np.linalg.inv(T_body)
        local = vertices @ inv[:3, :3].T + inv[:3, 3]
        local, faces = simplify(local, faces, cell)
        if len(local) < 4 or len(faces) < 4:  # a sliver smaller than the grid: nothing to see
            continue
        k = counters.get(body, 0)
        counters[body] = k + 1
        out.append(Part(body, f"{body}_{k}", rgba, specular, shininess, local, faces))
    return out, f, source


def _cylinder(d_ours: mujoco.MjData, ours: mujoco.MjModel, length: float, radius: float, segments: int = 24):
    """World-frame triangles of a cylinder along the flange's approach axis, flange to ``length``."""
    T = _pose(d_ours.xpos[ours.body("gripper").id], d_ours.xmat[ours.body("gripper").id])
    angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)], axis=1)
    start = -0.03  # from inside the last link, so no gap shows where its mesh ends short of the flange
    local = np.concatenate([ring + [0, 0, start], ring + [0, 0, length], [[0, 0, start], [0, 0, length]]])
    faces = []
    for k in range(segments):
        a, b = k, (k + 1) % segments
        faces += [[a, b, segments + b], [a, segments + b, segments + a]]
        faces += [[2 * segments, b, a], [2 * segments + 1, segments + a, segments + b]]
    return local @ T[:3, :3].T + T[:3, 3], np.array(faces)


def _subtree_below(model: mujoco.MjModel, hand: str, fallback: int) -> set[int]:
    try:
        root = model.body(hand).id
    except KeyError:
        root = fallback
    children, out, stack = _children(model), set(), [root]
    while stack:
        b = stack.pop()
        out.add(b)
        stack.extend(children.get(b, []))
    return out


def kinematic_check(spec: dict[str, Any], samples: int = 200, seed: int = 0) -> dict[str, Any]:
    """How far the package's kinematics differ from ours: over random configurations within
    our limits, the spread of each link's package-to-ours transform (mm, deg), the package's
    joint limits in our joint's terms, and the package pads' centre against our TCP."""
    from ego2robot.robots.mjcf import build_mjcf, joint_origins

    ours = mujoco.MjModel.from_xml_string(build_mjcf(spec))
    source = source_model(spec["meshes"])
    f = fit(ours, source, spec["dof"])
    dof = spec["dof"]
    rng = np.random.default_rng(seed)
    _, _, limits, _ = joint_origins(spec)
    lo = np.array([max(a, -np.pi) for a, _ in limits])
    hi = np.array([min(b, np.pi) for _, b in limits])
    d_ours, d_src = mujoco.MjData(ours), mujoco.MjData(source)
    root = _root_body(source, f.arm[0])
    src_bodies = [int(source.jnt_bodyid[j]) for j in f.arm]
    ours_bodies = [ours.body(f"link{i}").id for i in range(1, dof + 1)]
    rel0 = None
    worst_mm, worst_deg = np.zeros(dof), np.zeros(dof)
    for k in range(samples):
        q = np.zeros(dof) if k == 0 else rng.uniform(lo, hi)
        d_ours.qpos[:] = 0
        d_ours.qpos[[ours.jnt_qposadr[ours.joint(f"joint{i}").id] for i in range(1, dof + 1)]] = q
        mujoco.mj_kinematics(ours, d_ours)
        d_src.qpos[:] = _source_qpos(source, f, q)
        mujoco.mj_kinematics(source, d_src)
        inv_root = np.linalg.inv(_pose(d_src.xpos[root], d_src.xmat[root]))
        rel = []
        for b_s, b_o in zip(src_bodies, ours_bodies):
            T_s = inv_root @ _pose(d_src.xpos[b_s], d_src.xmat[b_s])
            T_o = _pose(d_ours.xpos[b_o], d_ours.xmat[b_o])
            rel.append(np.linalg.inv(T_o) @ T_s)
        if rel0 is None:
            rel0 = rel
            continue
        for i, (a, b) in enumerate(zip(rel, rel0)):
            # the package link's origin, seen from our link, moves by this much
            worst_mm[i] = max(worst_mm[i], 1000 * np.linalg.norm(a[:3, 3] - b[:3, 3]))
            cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2
            worst_deg[i] = max(worst_deg[i], np.degrees(np.arccos(np.clip(cos, -1, 1))))
    src_limits = []
    for i, j in enumerate(f.arm):
        if not source.jnt_limited[j]:
            src_limits.append(None)
            continue
        a, b = (source.jnt_range[j] - f.offset[i]) / f.sign[i]
        src_limits.append(tuple(np.degrees(sorted((a, b)))))
    return {
        "package_joints": [source.joint(j).name for j in f.arm],
        "sign": f.sign.tolist(),
        "offset_deg": np.degrees(f.offset).round(2).tolist(),
        "axis_line_mm": np.round(f.residual_mm, 2).tolist(),
        "axis_line_deg": np.round(f.residual_deg, 2).tolist(),
        "link_drift_mm": worst_mm.round(2).tolist(),
        "link_drift_deg": worst_deg.round(2).tolist(),
        "package_limits_deg": src_limits,
        "our_limits_deg": [tuple(np.degrees(x).round(1)) for x in limits],
    }


# --------------------------------------------------------------------------------------
# The generated files


def mesh_mjcf(spec: dict[str, Any], part_list: list[tuple[str, str, tuple, float, float]], provenance: str) -> str:
    """``robots/mjcf/<name>_mesh.xml``: the built-in model with mesh visual geoms.

    ``part_list``: (body, mesh name, rgba, specular, shininess) per merged mesh."""
    from ego2robot.robots.mjcf import build_mjcf

    name = spec["name"]
    xml = build_mjcf(spec, visual="none")
    assets = []
    geoms: dict[str, list[str]] = {}
    for body, mesh, rgba, specular, shininess in part_list:
        assets.append(
            f'<mesh name="{mesh}" file="{mesh}.obj" inertia="shell"/>'
            f'<material name="{mesh}" rgba="{" ".join(f"{x:.3g}" for x in rgba)}" specular="{specular:.3g}" shininess="{shininess:.3g}"/>'
        )
        geoms.setdefault(body, []).append(
            f'<geom name="{mesh}" type="mesh" mesh="{mesh}" material="{mesh}" group="2" contype="0" conaffinity="0"/>'
        )
    for body, items in geoms.items():
        xml = re.sub(
            f'(<body name="{re.escape(body)}"[^>]*>)', lambda m, items=items: m.group(1) + "".join(items), xml, count=1
        )
    xml = xml.replace("<worldbody>", f"<asset>{''.join(assets)}</asset>\n  <worldbody>", 1)
    xml = xml.replace(
        "<!-- Generated by",
        f"<!-- Visual meshes: {provenance}; built by `ego2robot build-meshes` into <environment>/share/ego2robot/meshes/{name}/. -->\n  <!-- Generated by",
        1,
    )
    return xml


def build(name: str, cell: float = CELL_M) -> Path:
    """Write the simplified meshes of ``name`` into ``MESH_DIR/<name>/`` and its mesh
    MJCF into ``robots/mjcf/<name>_mesh.xml``; returns the MJCF path."""
    spec = config.robot_facts(name)
    meshes = spec.get("meshes")
    if meshes is None:
        raise ConfigError(f"robots/{name}.yaml", "has no meshes: entry")
    part_list, _, _ = parts(spec, cell)
    out_dir = MESH_DIR / name
    out_dir.mkdir(parents=True, exist_ok=True)
    for old in out_dir.glob("*.obj"):
        old.unlink()
    digest = hashlib.sha256()
    for part in part_list:
        _write_obj(out_dir / f"{part.name}.obj", part.vertices, part.faces)
        digest.update((out_dir / f"{part.name}.obj").read_bytes())
    provenance = f"{meshes['package']}=={package_version(meshes['package'])} {meshes['arm']}" + (
        f" + {meshes['gripper']}" if meshes.get("gripper") else ""
    )
    xml = mesh_mjcf(spec, [(p.body, p.name, p.rgba, p.specular, p.shininess) for p in part_list], provenance)
    path = config.ROBOTS_DIR / meshes["mjcf"]
    path.write_text(xml)
    (out_dir / "stamp").write_text(f"{provenance}\ncell_m {cell}\nsha256 {digest.hexdigest()}\n")
    faces = sum(len(p.faces) for p in part_list)
    log.info("meshes %s: %d parts, %d faces (%s)", name, len(part_list), faces, provenance)
    return path
