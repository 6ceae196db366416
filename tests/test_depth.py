"""Scene depth: the support-plane built-in against the synthetic ground truth, and the
TorchScript plug-in path with a tiny randomly initialised model."""

from __future__ import annotations

import numpy as np
import torch

from ego2robot.action import retarget
from ego2robot.geometry.plane import plane_depth
from ego2robot.sim.scene import TABLE_TOP_Z
from ego2robot.visual import depth
from tests.shipped_settings import shipped_grasp

GRASP = shipped_grasp()  # the action section of the shipped params.yaml


def test_plane_fit_and_depth_on_the_synthetic_table(synthetic_episode):
    ep = synthetic_episode
    points = []
    for side in ep.meta.hands:
        grasp = retarget.grasp_frames(ep.animation.keypoints_world(side), side, **GRASP)
        events = depth.grasp_events(grasp.width)
        assert len(events) >= 2  # a grasp and a release
        points.append(grasp.position[events])
    points = np.concatenate(points)
    normal, offset = depth.fit_support_plane(points)
    assert normal @ np.array([0, 0, 1.0]) > 0.98  # the table is horizontal
    # the objects' centres sit a few centimetres above the plane, which lies near the table top
    above = points @ normal - offset
    assert (above >= -1e-9).all() and (above < 0.06).all()
    under = (offset - points[:, :2] @ normal[:2]) / normal[2]
    assert np.abs(under - TABLE_TOP_Z).max() < 0.05  # the grasp height: objects are a few cm tall
    t = ep.meta.num_frames // 2
    z = plane_depth(normal, offset, ep.meta.intrinsics, ep.animation.T_world_cam[t], ep.meta.width, ep.meta.height)
    gt = ep.rendered.depth_clean[t]
    table = np.isfinite(z) & (gt > 0) & (np.abs(gt - z) < 0.1)
    assert table.mean() > 0.3  # the plane explains a large part of the scene
    assert np.median(np.abs(gt[table] - z[table])) < 0.05


def test_collinear_points_use_the_up_hint():
    points = np.array([[0.0, 0.0, 0.8], [0.5, 0.1, 0.8], [0.25, 0.05, 0.8]])
    normal, offset = depth.fit_support_plane(points)
    np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-9)
    assert abs(offset - 0.8) < 1e-9


def test_torchscript_plugin_loads_and_scales(tmp_path):
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Conv2d(3, 4, 3, padding=1), torch.nn.ReLU(), torch.nn.Conv2d(4, 1, 3, padding=1), torch.nn.Softplus()
    )
    path = tmp_path / "tiny_depth.pt"
    torch.jit.script(net).save(str(path))
    model = depth.TorchScriptDepth(path)
    rgb = np.random.default_rng(0).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    relative = model(rgb)
    assert relative.shape == (24, 32) and np.isfinite(relative).all() and (relative > 0).all()
    plane = np.full((24, 32), 2.0, np.float32)
    metric = depth.scale_to_plane(relative, plane, np.zeros((24, 32), bool))
    assert abs(np.median(metric) - 2.0) < 1e-5
