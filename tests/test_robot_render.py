"""Rendering the robot from the source camera: masks, depth and App. A.6 colours."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest

from ego2robot import config
from ego2robot.geometry.camera import invert_transform, look_at_rotation, project, transform_points
from ego2robot.render.robot_render import RobotScene, robot_colour
from ego2robot.robots import ik
from ego2robot.robots.registry import load_robot

RENDER = config.load_params()["render"]


def test_colour_is_deterministic_and_in_the_hsv_ranges():
    a = robot_colour("synthetic", "right-000", "panda", RENDER)
    assert np.array_equal(a, robot_colour("synthetic", "right-000", "panda", RENDER))
    assert not np.array_equal(a, robot_colour("synthetic", "right-001", "panda", RENDER))
    for episode in range(50):
        h, s, v = colorsys.rgb_to_hsv(*robot_colour("s", str(episode), "ur5e", RENDER))
        assert 0.3 - 1e-9 <= s <= 1 and 0.4 - 1e-9 <= v <= 1


def test_render_masks_and_depth():
    robot = load_robot("panda")
    base = np.eye(4)
    q = robot.home_qpos()
    tcp = ik.forward_tcp(robot, q)[0]
    camera = np.eye(4)
    camera[:3, 3] = tcp[:3, 3] + [1.2, 0.6, 0.4]
    camera[:3, :3] = look_at_rotation(np.array([0.3, 0.0, 0.5]) - camera[:3, 3])
    K = np.array([[140.0, 0, 79.5], [0, 140.0, 59.5], [0, 0, 1]])
    with RobotScene(robot, {"robot/": base}, 160, 120, RENDER, colour=np.array([0.2, 0.8, 0.3])) as scene:
        frame = scene.render(q, K, camera)
    assert frame.robot_mask.mean() > 0.02 and (frame.gripper_mask <= frame.robot_mask).all()
    assert frame.gripper_mask.any() and (frame.robot_mask & ~frame.gripper_mask).any()
    # the gripper pixels surround the projected TCP, at about its depth
    tcp_cam = transform_points(invert_transform(camera), tcp[:3, 3])
    u, v = np.round(project(tcp_cam, K)).astype(int)
    ys, xs = np.nonzero(frame.gripper_mask)
    assert np.min(np.hypot(xs - u, ys - v)) < 4
    assert abs(np.median(frame.depth[frame.gripper_mask]) - tcp_cam[2]) < 0.08
    # robot pixels carry the randomised colour (shaded), background does not
    assert frame.rgb[frame.robot_mask][:, 1].mean() > frame.rgb[frame.robot_mask][:, 0].mean()


def _camera_on_panda() -> np.ndarray:
    """T_world_cam of a camera at (1.1, -0.5, 0.9) m looking at (0.3, 0, 0.4) m: a view of
    the panda at its home pose."""
    camera = np.eye(4)
    camera[:3, 3] = [1.1, -0.5, 0.9]
    camera[:3, :3] = look_at_rotation(np.array([0.3, 0.0, 0.4]) - camera[:3, 3])
    return camera


def test_two_passes_give_what_mujocos_renderer_gives_in_three_and_depth_equals_mj_ray():
    import mujoco

    from ego2robot.render.camera import pixel_rays
    from ego2robot.robots.mjcf import VISUAL_GROUP

    robot = load_robot("panda")
    q = robot.home_qpos()
    camera = _camera_on_panda()
    K = np.array([[150.0, 0, 83.2], [0, 148.0, 57.9], [0, 0, 1]])
    with RobotScene(robot, {"robot/": np.eye(4)}, 160, 120, RENDER, colour=np.array([0.7, 0.4, 0.2])) as scene:
        frame = scene.render(q, K, camera)
        with mujoco.Renderer(scene.model, 120, 160) as reference:  # one render per buffer
            reference.update_scene(scene.data, camera="view", scene_option=scene.option)
            rgb = reference.render()
            reference.enable_depth_rendering()
            depth = reference.render()
            reference.enable_segmentation_rendering()
            label = scene.geom_class[reference.render()[..., 0] + 1]
    assert np.array_equal(frame.rgb, rgb)
    assert np.array_equal(frame.robot_mask, label > 0) and np.array_equal(frame.gripper_mask, label == 2)
    assert np.abs(frame.depth - depth)[frame.robot_mask].max() < 1e-4
    # The depth of a robot pixel is the distance to the first robot surface along its ray.
    # MuJoCo draws curved primitives as facets (sag up to ~0.4 mm) while mj_ray hits the
    # exact surface, and a silhouette pixel's centre ray may pass the edge it was drawn
    # with, so the bound is on most pixels, not every one.
    groups = np.zeros(6, np.uint8)
    groups[VISUAL_GROUP] = 1
    ys, xs = np.nonzero(frame.robot_mask)
    pick = np.linspace(0, len(ys) - 1, 60).astype(int)
    rays = pixel_rays(K, camera, np.stack([xs[pick], ys[pick]], axis=1).astype(float))
    geom = np.zeros(1, np.int32)
    errors = []
    for y, x, ray in zip(ys[pick], xs[pick], rays):
        distance = mujoco.mj_ray(scene.model, scene.data, camera[:3, 3], ray, groups, 1, -1, geom)
        if distance > 0:
            errors.append(abs(frame.depth[y, x] / (ray @ camera[:3, 2]) - distance))
    assert len(errors) >= 50
    assert np.median(errors) < 0.0005 and np.percentile(errors, 75) < 0.001


def test_scene_as_a_context_manager_closes_on_leaving_the_block_also_on_an_exception():
    robot = load_robot("panda")
    q = robot.home_qpos()
    camera = _camera_on_panda()
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    bases = {"robot/": np.eye(4)}
    with RobotScene(robot, bases, 64, 48, RENDER) as scene:
        assert scene.render(q, K, camera).robot_mask.any()
    with pytest.raises(RuntimeError, match=r"after close\(\)"):
        scene.render(q, K, camera)
    scene.close()  # closing again is harmless
    with pytest.raises(ValueError, match="inside the block"), RobotScene(robot, bases, 64, 48, RENDER) as failed:
        raise ValueError("inside the block")
    with pytest.raises(RuntimeError, match=r"after close\(\)"):
        failed.render(q, K, camera)
