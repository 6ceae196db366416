"""Render the synthetic scene: RGB, the person's mask, depth, and the clean plate.

Per frame the arms' bone capsules, the objects and the head camera are posed, then one
scene update serves the RGB, segmentation and depth passes with the person shown, and a
second update with the person's geom group hidden serves the clean plate and its depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ego2robot.geometry.camera import CV_TO_MUJOCO
from ego2robot.geometry.rotations import matrix_to_quat_wxyz, quat_z_to
from ego2robot.sim import human_hand
from ego2robot.sim.motion import SHOULDER, Animation
from ego2robot.sim.scene import FOREARM, OBJECTS, PALM_CENTRE, PALM_HALF, PERSON_GROUP, bone_body, object_body

# The wrist keypoint sits this far inside the surface the camera sees (m): the forearm
# capsule is shifted away from the camera so its near side passes just over the keypoint,
# which makes the rendered depth at the projected wrist equal the keypoint's depth.
SURFACE_DEPTH = 0.0003


@dataclass
class RenderedEpisode:
    rgb: np.ndarray  # (T, H, W, 3) uint8
    arm_mask: np.ndarray  # (T, H, W) bool, the person's visible pixels
    object_mask: np.ndarray  # (T, H, W) bool, the objects' visible pixels (in front of everything, the arm included)
    depth: np.ndarray  # (T, H, W) float32, z-depth (m) with the person
    clean_plate: np.ndarray  # (T, H, W, 3) uint8, the same frame with the person hidden
    depth_clean: np.ndarray  # (T, H, W) float32, z-depth (m) without the person


def _set_mocap(model: mujoco.MjModel, data: mujoco.MjData, body: str, position, quat) -> None:
    mocap_id = model.body_mocapid[model.body(body).id]
    data.mocap_pos[mocap_id] = position
    data.mocap_quat[mocap_id] = quat


def _capsule_between(model, data, body: str, a: np.ndarray, b: np.ndarray) -> None:
    _set_mocap(model, data, body, 0.5 * (a + b), quat_z_to(b - a))


def pose_arm(model, data, animation: Animation, side: str, t: int) -> None:
    """Place one arm's capsules for frame ``t``: bones between keypoints, palm, forearm."""
    R = animation.hand_rotation[side][t]
    wrist = animation.wrist[side][t]
    keypoints = wrist + human_hand.hand_keypoints(animation.closure[side][t], side) @ R.T
    for parent, child in human_hand.BONES:
        _capsule_between(model, data, bone_body(side, child), keypoints[parent], keypoints[child])
    mirror = 1.0 if side == "right" else -1.0
    palm_local = np.array([PALM_CENTRE[0], mirror * PALM_CENTRE[1], SURFACE_DEPTH - PALM_HALF[2]])
    _set_mocap(model, data, f"{side}_palm", wrist + R @ palm_local, matrix_to_quat_wxyz(R))
    # Shift the forearm away from the camera so the keypoint sits just under its near
    # surface (see SURFACE_DEPTH); the shift is along the line of sight through the wrist.
    to_camera = animation.T_world_cam[t][:3, 3] - wrist
    drop = -to_camera / np.linalg.norm(to_camera) * (FOREARM[1] - SURFACE_DEPTH)
    elbow = animation.elbow[side][t]
    _capsule_between(model, data, f"{side}_forearm", elbow + drop, wrist + drop)
    _capsule_between(model, data, f"{side}_upper_arm", SHOULDER[side], elbow)


def pose_frame(model, data, animation: Animation, t: int) -> None:
    """Pose everything for frame ``t`` and run forward kinematics."""
    for side in animation.wrist:
        pose_arm(model, data, animation, side, t)
    for name, poses in animation.object_poses.items():
        _set_mocap(model, data, object_body(name), poses[t][:3, 3], matrix_to_quat_wxyz(poses[t][:3, :3]))
    camera = model.camera("head").id
    T = animation.T_world_cam[t]
    model.cam_pos[camera] = T[:3, 3]
    model.cam_quat[camera] = matrix_to_quat_wxyz(T[:3, :3] @ CV_TO_MUJOCO)
    mujoco.mj_forward(model, data)


def render_episode(model: mujoco.MjModel, animation: Animation, width: int, height: int) -> RenderedEpisode:
    """Render every frame of ``animation`` (see the module docstring for the passes)."""
    data = mujoco.MjData(model)
    num_frames = len(animation.T_world_cam)
    person_geoms = np.flatnonzero(model.geom_group == PERSON_GROUP)
    object_bodies = [model.body(object_body(o.name)).id for o in OBJECTS]
    object_geoms = np.flatnonzero(np.isin(model.geom_bodyid, object_bodies))
    shown = mujoco.MjvOption()
    hidden = mujoco.MjvOption()
    hidden.geomgroup[PERSON_GROUP] = 0
    out = RenderedEpisode(
        rgb=np.empty((num_frames, height, width, 3), np.uint8),
        arm_mask=np.empty((num_frames, height, width), bool),
        object_mask=np.empty((num_frames, height, width), bool),
        depth=np.empty((num_frames, height, width), np.float32),
        clean_plate=np.empty((num_frames, height, width, 3), np.uint8),
        depth_clean=np.empty((num_frames, height, width), np.float32),
    )
    with mujoco.Renderer(model, height, width) as renderer:
        for t in range(num_frames):
            pose_frame(model, data, animation, t)
            renderer.update_scene(data, camera="head", scene_option=shown)
            out.rgb[t] = renderer.render()
            renderer.enable_segmentation_rendering()
            segmentation = renderer.render()
            renderer.disable_segmentation_rendering()
            is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            out.arm_mask[t] = is_geom & np.isin(segmentation[..., 0], person_geoms)
            out.object_mask[t] = is_geom & np.isin(segmentation[..., 0], object_geoms)
            renderer.enable_depth_rendering()
            out.depth[t] = renderer.render()
            renderer.update_scene(data, camera="head", scene_option=hidden)
            out.depth_clean[t] = renderer.render()
            renderer.disable_depth_rendering()
            out.clean_plate[t] = renderer.render()
    return out
