"""Mesh models (robots/mjcf/<name>_mesh.xml, ego2robot.robots.meshes): the real meshes on
our kinematics, with the model contract of the built-in models unchanged."""

from __future__ import annotations

from importlib import metadata

import mujoco
import numpy as np
import pytest

from ego2robot import config
from ego2robot.render.robot_render import RobotScene
from ego2robot.robots import facts, ik, meshes
from ego2robot.robots.mjcf import VISUAL_GROUP
from ego2robot.robots.registry import load_robot

PARAMS = config.load_params()
ALL15 = PARAMS["robots"]["sets"]["all15"]
MESHED = [n for n in ALL15 if config.robot_facts(n).get("meshes")]


def test_which_morphologies_have_meshes():
    # docs/robots.md: the robosuite / gym-aloha arms whose kinematics are those of Table 3
    assert MESHED == ["panda", "kinova_gen3", "sawyer", "xarm7", "ur5e", "viperx"]


@pytest.fixture(scope="module", params=MESHED)
def pair(request):
    if not meshes.meshes_built(request.param):
        pytest.fail(f"meshes of {request.param} not built: `make install` (ego2robot build-meshes)")
    return load_robot(request.param, prefer="mesh"), load_robot(request.param)


def test_visual_geoms_are_the_meshes(pair):
    mesh, builtin = pair
    m = mesh.model
    visual = np.flatnonzero(m.geom_group == VISUAL_GROUP)
    assert mesh.source == "mesh" and len(visual) >= 5
    assert (m.geom_type[visual] == mujoco.mjtGeom.mjGEOM_MESH).all()
    assert (m.geom_contype[visual] == 0).all() and (m.geom_conaffinity[visual] == 0).all()
    # the collision geoms are the built-in primitives, in their own group
    collide = lambda model: sorted(model.geom(g).name for g in range(model.ngeom) if model.geom_contype[g])  # noqa: E731
    assert collide(m) == collide(builtin.model)
    assert set(m.geom_group[m.geom_contype > 0]) == {3}
    # every finger and the hand have meshes (the gripper mask covers them)
    bodies = {m.body(m.geom_bodyid[g]).name for g in visual}
    assert {"base", "gripper", "finger_left", "finger_right"} <= bodies


def test_same_kinematics_tcp_and_stroke(pair):
    mesh, builtin = pair
    assert [mesh.model.joint(j).name for j in range(mesh.model.njnt)] == [
        builtin.model.joint(j).name for j in range(builtin.model.njnt)
    ]
    assert np.array_equal(mesh.model.jnt_range, builtin.model.jnt_range)
    rng = np.random.default_rng(0)
    arm = builtin.arms[0]
    for _ in range(5):
        q = builtin.home_qpos()
        q[arm.qpos] = rng.uniform(np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi))
        a, b = ik.forward_tcp(mesh, q)[0], ik.forward_tcp(builtin, q)[0]
        assert np.allclose(a, b, atol=1e-9)
    lo, hi = (s / 1000.0 for s in mesh.facts["gripper"]["stroke_mm"])
    for width in np.linspace(lo, hi, 3):
        assert abs(facts.pad_gap(mesh, width) - width) <= 0.002
    assert facts.self_contacts(mesh, mesh.home_qpos()) == []


def test_finger_meshes_close_on_the_pads(pair):
    """The inner faces of the finger meshes are where the pads' are: the drawn gripper opens
    as wide as the commanded width (within 3 mm, the simplification grid)."""
    mesh, _ = pair
    m, d = mesh.model, mujoco.MjData(mesh.model)
    lo, hi = (s / 1000.0 for s in mesh.facts["gripper"]["stroke_mm"])
    for width in (lo, hi):
        q = mesh.home_qpos()
        mesh.set_width(q, width)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        tcp = d.site("tcp")
        jaw, approach = tcp.xmat.reshape(3, 3)[:, 2], tcp.xmat.reshape(3, 3)[:, 0]
        inner = {}
        for side, sign in (("left", 1.0), ("right", -1.0)):
            points = []
            for g in np.flatnonzero(m.geom_bodyid == m.body(f"finger_{side}").id):
                if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                    continue
                k = m.geom_dataid[g]
                v = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
                points.append(v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
            p = np.concatenate(points) - tcp.xpos
            distal = p[p @ approach > -0.02]
            inner[side] = np.min(sign * (distal @ jaw))
        assert abs(inner["left"] + inner["right"] - width) <= 0.003, (width, inner)


def test_render_stage_draws_the_meshes_by_default():
    """make demo's render jobs load what params.yaml names: the mesh models."""
    assert PARAMS["render"]["robot_model"] == "mesh" and PARAMS["render"]["colour_randomisation"] is False
    for name in MESHED:
        robot = load_robot(name, prefer=PARAMS["render"]["robot_model"])
        with RobotScene(robot, {"left/": np.eye(4), "right/": np.eye(4)}, 32, 24, PARAMS["render"]) as scene:
            m = scene.model
            visual = np.flatnonzero(m.geom_group == VISUAL_GROUP)
            assert (m.geom_type[visual] == mujoco.mjtGeom.mjGEOM_MESH).all() and len(visual) >= 10
    for name in sorted(set(ALL15) - set(MESHED)):
        assert load_robot(name, prefer="mesh").source == "builtin"


def _package_installed(name: str) -> bool:
    try:
        metadata.distribution(config.robot_facts(name)["meshes"]["package"])
    except metadata.PackageNotFoundError:
        return False
    return True


@pytest.mark.parametrize("name", MESHED)
def test_package_kinematics_agree_with_the_yaml(name):
    """The package model, posed like ours, moves like ours: over random configurations each
    package link stays within 3 mm / 0.5° of where our link carries its meshes
    (docs/robots.md lists the differences)."""
    if not _package_installed(name):
        pytest.skip("the mesh package is not installed (make install)")
    check = meshes.kinematic_check(config.robot_facts(name), samples=20)
    assert max(check["link_drift_mm"]) <= 3.0 and max(check["link_drift_deg"]) <= 0.5, check
