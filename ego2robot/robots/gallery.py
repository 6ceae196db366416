"""The robot gallery: every morphology in its home pose, open gripper, one PNG grid."""

from __future__ import annotations

from pathlib import Path

import cv2
import mujoco
import numpy as np

from ego2robot.robots.registry import Robot, load_robot


def render_home(robot: Robot, width: int = 320, height: int = 320) -> np.ndarray:
    """RGB image of ``robot`` at home with the gripper fully open, framed on its bounding box."""
    model = robot.model
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos()
    mujoco.mj_forward(model, data)
    points = np.concatenate([data.xpos[1:], data.site_xpos])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    extent = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    camera = mujoco.MjvCamera()
    camera.lookat[:] = centre
    camera.distance = 1.35 * extent + 0.2
    camera.azimuth, camera.elevation = 135.0, -22.0
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[2] = 1  # visual geoms only
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera=camera, scene_option=option)
        image = renderer.render()
        renderer.enable_segmentation_rendering()
        background = renderer.render()[..., 0] < 0
    image[background] = (246, 246, 244)
    return image


def gallery(names: list[str], path: str | Path, columns: int = 5, tile: int = 320, model: str = "mesh") -> Path:
    """Render all ``names`` into a labelled grid PNG at ``path`` (``model``: which model each
    morphology renders with, as ``render.robot_model``; the label says which)."""
    tiles = []
    for name in names:
        robot = load_robot(name, prefer=model)
        image = render_home(robot, tile, tile).copy()
        label = robot.facts["display_name"] + ("" if robot.source == "mesh" else " (built-in)")
        cv2.putText(image, label, (8, tile - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
        tiles.append(image)
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i : i + columns], axis=1) for i in range(0, len(tiles), columns)]
    grid = np.concatenate(rows, axis=0)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    return path
