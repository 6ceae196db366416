"""Load a morphology: its facts, its MuJoCo model, and the names IK and rendering need.

``prefer`` picks the model:

- ``"builtin"`` (the default here; IK, base search and the facts need nothing more): the
  primitives model ``robots/mjcf/<name>.xml`` generated from ``robots/<name>.yaml``;
- ``"mesh"`` (what the render stage and the gallery use by default, ``render.robot_model``):
  for a morphology with ``meshes:`` in its YAML, ``robots/mjcf/<name>_mesh.xml`` — the same
  joints, ``tcp``, pads and collision geoms with the real robot's meshes as visual geoms
  (:mod:`.meshes`; built by ``make install``); the built-in model for the others;
- ``"menagerie"``: a MuJoCo Menagerie model when ``MENAGERIE_ROOT`` provides it.

The log says which model is in use.
"""

from __future__ import annotations

import logging
from pathlib import Path

import mujoco
import numpy as np

from ego2robot import config
from ego2robot.errors import ConfigError
from ego2robot.robots import menagerie
from ego2robot.robots.meshes import MESH_DIR, load_spec, meshes_built
from ego2robot.robots.robot import Arm, Robot

__all__ = ["Arm", "Robot", "attach_instances", "load_robot", "mjcf_path"]  # Arm, Robot: re-exported from .robot

log = logging.getLogger(__name__)


def _arm(model: mujoco.MjModel, prefix: str, facts: dict) -> Arm:
    dof = facts["dof"]
    joints = [f"{prefix}joint{i}" for i in range(1, dof + 1)]
    ids = [model.joint(j).id for j in joints]
    fingers = [f"{prefix}finger_left", f"{prefix}finger_right"]
    continuous = np.array([not model.jnt_limited[i] for i in ids])
    lower = np.where(continuous, -np.inf, model.jnt_range[ids, 0])
    upper = np.where(continuous, np.inf, model.jnt_range[ids, 1])
    lo, hi = (s / 1000.0 for s in facts["gripper"]["stroke_mm"])
    return Arm(
        prefix=prefix,
        joints=joints,
        qpos=model.jnt_qposadr[ids].copy(),
        dofs=model.jnt_dofadr[ids].copy(),
        fingers=fingers,
        finger_qpos=np.array([model.jnt_qposadr[model.joint(f).id] for f in fingers]),
        tcp=f"{prefix}tcp",
        home=np.deg2rad(np.asarray(facts["home_deg"], dtype=float)),
        lower=lower,
        upper=upper,
        continuous=continuous,
        pads=(f"{prefix}pad_left", f"{prefix}pad_right"),
        finger_closed=np.full(2, lo / 2),
        finger_open=np.full(2, hi / 2),
        width_range=(lo, hi),
    )


def _spec(robot_or_name: Robot | str, path: Path) -> mujoco.MjSpec:
    """The model file as a spec; a mesh model's meshes are read from the built meshes."""
    name = robot_or_name.name if isinstance(robot_or_name, Robot) else robot_or_name
    if path.name.endswith("_mesh.xml"):
        return load_spec(path, name)
    return mujoco.MjSpec.from_file(str(path))


def attach_instances(spec: mujoco.MjSpec, robot: Robot, bases: dict[str, np.ndarray]) -> None:
    """Bolt one copy of ``robot``'s model into ``spec`` per ``prefix → world 4×4 base pose``;
    every name of a copy starts with its prefix."""
    for prefix, T in bases.items():
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.asarray(T[:3, :3], float).reshape(-1))
        frame = spec.worldbody.add_frame(pos=T[:3, 3], quat=quat)
        child = _spec(robot, robot.path)
        for body in child.worldbody.bodies:
            frame.attach_body(body, prefix, "")


def mjcf_path(name: str) -> Path:
    return config.ROBOTS_DIR / config.robot_facts(name)["mjcf"]


def load_robot(name: str, prefer: str = "builtin") -> Robot:
    """The model of morphology ``name`` (``prefer``: module docstring)."""
    if prefer not in ("builtin", "mesh", "menagerie"):
        raise ConfigError("render.robot_model", f"{prefer!r} is not one of builtin, mesh, menagerie")
    if prefer == "menagerie":
        if menagerie.menagerie_path(name) is not None:
            return menagerie.load_menagerie(name)
        log.info("robot %s: no Menagerie model under MENAGERIE_ROOT; using the built-in model", name)
    facts = config.robot_facts(name)
    path, source = mjcf_path(name), "builtin"
    if prefer == "mesh" and facts.get("meshes"):
        path, source = config.ROBOTS_DIR / facts["meshes"]["mjcf"], "mesh"
        if not meshes_built(name):
            raise ConfigError(
                f"{MESH_DIR / name}",
                f"the {name} meshes are not built: `make install` (or `ego2robot build-meshes {name}`) reads them "
                f"from the installed {facts['meshes']['package']} package",
            )
    model = _spec(name, path).compile()
    prefixes = [""] if facts["arms"] == 1 else ["left/", "right/"]
    log.info("robot %s: %s model %s", name, "mesh" if source == "mesh" else "built-in", path)
    return Robot(name, facts, model, [_arm(model, p, facts) for p in prefixes], source, path)
