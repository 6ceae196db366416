"""App. A.4 mask post-processing (step by step, on packed masks as the masks stage runs it) and
Eq. 9 compositing, unit by unit."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot.errors import ConfigError
from ego2robot.io import visual as visual_io
from ego2robot.visual import composite
from ego2robot.visual.masks import postprocess as mp


def _disc(shape, centre, radius):
    y, x = np.mgrid[: shape[0], : shape[1]]
    return (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius**2


def _post(masks: np.ndarray, **steps) -> np.ndarray:
    """:func:`mp.postprocess_packed` with only the steps ``steps`` sets switched on (no gap
    fill, no small-frame test, a 1 × 1 close, no temporal close otherwise)."""
    params = {
        "max_gap_fill_frames": 0,
        "min_area_ratio": 0.0,
        "median_window_frames": 11,
        "keep_own_pixels": False,
        "close_kernel_px": 1,
        "close_kernel_shape": "ellipse",
        "temporal_close_frames": 0,
        **steps,
    }
    width = masks.shape[2]
    return visual_io.unpack(mp.postprocess_packed(visual_io.pack(masks), width, params), width)


def test_chunks_cover_with_overlap():
    assert mp.chunk_ranges(1000, 400, 50) == [(0, 400), (350, 750), (700, 1000)]
    assert mp.chunk_ranges(300, 400, 50) == [(0, 300)]


def test_gap_fill_interpolates_shapes_not_pixels():
    masks = np.zeros((5, 40, 60), bool)
    masks[0] = _disc((40, 60), (22, 20), 8)
    masks[4] = _disc((40, 60), (30, 20), 12)  # moved 8 px and grew
    filled = _post(masks, max_gap_fill_frames=3)
    areas = [m.sum() for m in filled]
    assert areas[0] < areas[1] < areas[2] < areas[3] < areas[4]  # the shape grows steadily
    for k in (1, 2, 3):  # … and moves steadily; a pixel average would only give the overlap
        ys, xs = np.nonzero(filled[k])
        assert abs(xs.mean() - (22 + 8 * k / 4)) < 1.0
    long_gap = np.zeros((6, 40, 60), bool)
    long_gap[0], long_gap[5] = masks[0], masks[4]
    assert not _post(long_gap, max_gap_fill_frames=3)[1:5].any()  # 4 frames: not filled


def test_small_masks_take_the_nearest_valid_one():
    masks = np.stack([_disc((30, 30), (15, 15), 8)] * 12)
    masks[6] = _disc((30, 30), (15, 15), 4)  # a quarter of the area
    out = _post(masks, min_area_ratio=0.5)
    assert np.array_equal(out[6], masks[5])
    assert np.array_equal(out[5], masks[5])


def test_a_replaced_small_mask_keeps_its_own_pixels():
    """With params.yaml's ``keep_own_pixels`` a small frame takes the nearest
    valid mask united with its own: a part of the arm found only in that frame (here a patch
    away from the neighbours' disc, as a recorded arm that moved) stays masked."""
    masks = np.stack([_disc((30, 30), (15, 15), 8)] * 12)
    masks[6] = False
    masks[6, 2:5, 25:28] = True  # 9 px where no neighbour has the person
    paper = _post(masks, min_area_ratio=0.5)
    kept = _post(masks, min_area_ratio=0.5, keep_own_pixels=True)
    assert not paper[6, 2:5, 25:28].any()  # the paper's replacement drops it
    assert np.array_equal(kept[6], masks[5] | masks[6])
    assert np.array_equal(kept[5], masks[5])


def test_temporal_close_restores_a_dropped_forearm_and_does_not_grow_a_moving_edge():
    T, H, W = 9, 20, 40
    masks = np.zeros((T, H, W), bool)
    masks[:, 5:15, 5:15] = True  # a resting forearm...
    masks[4, 5:15, 5:10] = False  # ...that the segmenter drops in frame 4 for half its width
    for t in range(T):
        masks[t, 2:4, 20 + 2 * t : 24 + 2 * t] = True  # a hand moving right, 2 px a frame
    out = _post(masks, temporal_close_frames=3)
    assert out[4, 5:15, 5:15].all()  # restored
    assert np.array_equal(out[:, 2:4], masks[:, 2:4])  # the moving edge is where it was
    assert np.array_equal(out[[0, -1]], masks[[0, -1]])  # no side to close with
    assert np.array_equal(_post(masks, temporal_close_frames=0), masks)
    gap = masks.copy()
    gap[4:7, 5:15, 5:10] = False  # dropped for three frames: k = 1 sees no pixel before and after
    assert (
        not _post(gap, temporal_close_frames=1)[5, 5:15, 5:10].any()
        and _post(gap, temporal_close_frames=3)[5, 5:15, 5:10].all()
    )


def test_close_fills_a_thin_crack():
    mask = np.zeros((1, 30, 30), bool)
    mask[0, 5:25, 5:25] = True
    mask[0, 15, 5:25] = False
    for shape in mp.KERNEL_SHAPES:
        assert _post(mask, close_kernel_px=5, close_kernel_shape=shape)[0, 15, 10:20].all(), shape
    with pytest.raises(ConfigError, match="close_kernel_shape"):
        _post(mask, close_kernel_px=5, close_kernel_shape="disc")


def _frames():
    H, W = 20, 20
    inpainted = np.zeros((H, W, 3), np.uint8)
    rendered = np.full((H, W, 3), 200, np.uint8)
    robot = np.zeros((H, W), bool)
    robot[5:15, 5:15] = True
    gripper = np.zeros((H, W), bool)
    gripper[10:15, 5:15] = True
    return inpainted, rendered, robot, gripper


def test_arm_body_is_drawn_over_everything():
    inpainted, rendered, robot, gripper = _frames()
    near_scene = np.full(robot.shape, 0.1)  # scene nearer than the robot everywhere
    out, shown = composite.composite_depth_aware(
        inpainted, rendered, robot, gripper, near_scene, np.full(robot.shape, 1.0), np.zeros_like(robot), 5, 1, 0.0
    )
    assert shown[5:10, 5:15].all() and (out[5:10, 5:15] == 200).all()
    assert not shown[10:15].any()  # the gripper is behind the nearer scene
    assert (out[~robot] == 0).all()  # outside the robot: the inpainted frame


def test_gripper_hidden_behind_nearer_scene_only():
    inpainted, rendered, robot, gripper = _frames()
    scene = np.full(robot.shape, 2.0)
    scene[10:15, 5:10] = 0.5  # an object in front of half the gripper
    _, shown = composite.composite_depth_aware(
        inpainted, rendered, robot, gripper, scene, np.full(robot.shape, 1.0), np.zeros_like(robot), 5, 1, 0.0
    )
    assert not shown[10:15, 5:10].any() and shown[10:15, 10:15].all()


def test_gripper_shown_inside_the_dilated_hand_mask():
    inpainted, rendered, robot, gripper = _frames()
    scene = np.full(robot.shape, 0.5)  # nearer than the gripper everywhere
    hand = np.zeros_like(robot)
    hand[12, 8] = True  # dilated 5×5: rows 10–14, columns 6–10
    _, shown = composite.composite_depth_aware(
        inpainted, rendered, robot, gripper, scene, np.full(robot.shape, 1.0), hand, 5, 1, 0.0
    )
    assert shown[10:15, 6:11].all()
    assert not shown[10:15, 11:15].any() and not shown[10:15, 5].any()
