"""OpenCV → MuJoCo camera: projections within 0.5 px, rendered depth equals mj_ray."""

from __future__ import annotations

import mujoco
import numpy as np

from ego2robot.geometry.camera import invert_transform, look_at_rotation, project, transform_points
from ego2robot.render.camera import pixel_rays, set_camera

W, H = 320, 240
SCENE = f"""<mujoco><statistic extent="2" center="0 0 1"/>
<asset><material name="glow" emission="1" rgba="1 0 0 1"/></asset>
<visual><global offwidth="{W}" offheight="{H}"/><quality offsamples="0"/></visual>
<worldbody><light pos="0 0 3" dir="0 0 -1"/>
<geom name="floor" type="plane" size="3 3 0.1" rgba="0.6 0.6 0.6 1"/>
<geom name="box" type="box" size="0.15 0.1 0.08" pos="0.7 0.1 0.08" euler="0 0 0.4" rgba="0.2 0.4 0.8 1"/>
<body name="marker" mocap="true"><geom type="sphere" size="0.003" material="glow" contype="0" conaffinity="0"/></body>
<camera name="cam" pos="0 0 0"/></worldbody></mujoco>"""


def _setup():
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    K = np.array([[260.0, 0, 148.3], [0, 255.0, 126.7], [0, 0, 1]])  # off-centre principal point
    T = np.eye(4)
    T[:3, 3] = [-0.2, -0.1, 0.9]
    T[:3, :3] = look_at_rotation(np.array([0.7, 0.1, 0.0]) - T[:3, 3])
    set_camera(model, 0, K, T, W, H)
    return model, data, K, T


def test_projection_matches_the_rendered_marker():
    model, data, K, T = _setup()
    rng = np.random.default_rng(0)
    with mujoco.Renderer(model, H, W) as renderer:
        checked = 0
        for _ in range(8):
            uv_target = rng.uniform([40, 40], [W - 40, H - 40])
            depth = rng.uniform(0.5, 0.9)
            point = T[:3, 3] + pixel_rays(K, T, uv_target[None])[0] * depth
            data.mocap_pos[0] = point
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, "cam")
            image = renderer.render()
            ys, xs = np.nonzero((image[..., 0] > 200) & (image[..., 1] < 60) & (image[..., 2] < 60))
            if len(xs) == 0:
                continue  # hidden behind the box
            uv = project(transform_points(invert_transform(T), point), K)
            assert np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]) < 0.5
            checked += 1
    assert checked >= 6


def test_rendered_depth_equals_mj_ray_distance():
    model, data, K, T = _setup()
    data.mocap_pos[0] = [10, 10, 10]
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, H, W) as renderer:
        renderer.enable_depth_rendering()
        renderer.update_scene(data, "cam")
        depth = renderer.render()
    pixels = np.array([[u, v] for u in range(10, W, 37) for v in range(10, H, 29)], float)
    rays = pixel_rays(K, T, pixels)
    optical = T[:3, 2]
    geomid = np.zeros(1, np.int32)
    for (u, v), ray in zip(pixels.astype(int), rays):
        distance = mujoco.mj_ray(model, data, T[:3, 3], ray, None, 1, -1, geomid)
        if distance < 0:
            continue
        assert abs(depth[v, u] / (ray @ optical) - distance) < 0.001
