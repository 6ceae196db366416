"""The model plug-ins (SAM 3 video masks, Depth Anything) on tiny randomly initialised
checkpoints of the real architectures (tests/tiny_models.py), loaded through the plug-ins'
own local-checkpoint path: shapes, dtypes, prompts, chunk merging, devices, one-line errors
for a missing or wrong folder, and no network access. `make test` installs the models
extra (`make models`) these need."""

from __future__ import annotations

import copy
import socket
from importlib.metadata import entry_points

import numpy as np
import pytest

from ego2robot.errors import ConfigError
from ego2robot.visual import depth as depth_lib
from tests import tiny_models


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("checkpoints")
    return {
        "depth": tiny_models.depth_anything(root / "depth_anything"),
        "metric": tiny_models.depth_anything(root / "depth_anything_metric", metric=True),
        "sam3": tiny_models.sam3_video(root / "sam3"),
    }


@pytest.fixture
def no_network(monkeypatch):
    """Every inet connection attempt is refused and recorded."""
    attempts = []
    real = socket.socket.connect

    def refuse(self, address):
        if self.family in (socket.AF_INET, socket.AF_INET6):
            attempts.append(address)
            raise OSError("network blocked by the test")
        return real(self, address)

    monkeypatch.setattr(socket.socket, "connect", refuse)
    return attempts


def _frames(n=5, height=40, width=56):
    rng = np.random.default_rng(1)
    return rng.integers(0, 255, (n, height, width, 3), dtype=np.uint8)


def test_the_plugins_are_registered_entry_points():
    assert {ep.name: ep.value for ep in entry_points(group="ego2robot.segmenters")}[
        "sam3"
    ] == "ego2robot.models.sam3_video:make_segmenter"
    assert {ep.name: ep.value for ep in entry_points(group="ego2robot.depth_models")}["depth_anything"] == (
        "ego2robot.models.depth_anything:make_depth_model"
    )
    assert {ep.name: ep.value for ep in entry_points(group="ego2robot.inpainters")}["propainter"] == (
        "ego2robot.models.propainter:make_inpainter"
    )


def test_depth_anything_gives_a_float_map_of_the_frame_size(checkpoints, no_network):
    from ego2robot.models.depth_anything import make_depth_model

    model = make_depth_model({"checkpoint": str(checkpoints["depth"]), "device": "auto", "dtype": "auto"})
    if not _cuda():
        assert model.device.type == "cpu" and str(model.dtype) == "torch.float32"  # auto on a machine without CUDA
    assert model.relative and model.disparity  # Depth Anything V2's relative output is inverse depth
    out = model(_frames(1, 45, 61)[0])  # an odd size: the processor resizes to a multiple of 14 and back
    assert out.shape == (45, 61) and out.dtype == np.float32 and np.isfinite(out).all()
    metric = make_depth_model({"checkpoint": str(checkpoints["metric"])})
    assert not metric.relative and not metric.disparity
    assert metric(_frames(1)[0]).shape == (40, 56)
    assert no_network == []


def test_disparity_is_aligned_to_the_plane_in_inverse_depth():
    yy, _ = np.mgrid[:30, :40]
    plane = 1.0 + yy / 10.0  # metres, a tilted floor
    disparity = 3.0 / plane + 0.7  # what a relative model gives: inverse depth up to scale and shift
    hand = np.zeros(plane.shape, bool)
    hand[10:20, 10:20] = True
    disparity[hand] = 3.0 / 0.4 + 0.7  # a hand 40 cm away, left out of the fit
    z = depth_lib.align_disparity_to_plane(disparity, plane, hand)
    np.testing.assert_allclose(z[~hand], plane[~hand], rtol=1e-6)
    np.testing.assert_allclose(z[hand], 0.4, rtol=1e-6)
    # scaling the inverse of the disparity instead keeps the shift: wrong away from the median
    naive = depth_lib.scale_to_plane(1.0 / disparity, plane, hand)
    assert np.abs(naive[~hand] - plane[~hand]).max() > 0.1


def test_sam3_text_prompt_gives_one_person_mask_per_frame(checkpoints, no_network):
    from ego2robot.models.sam3_video import make_segmenter

    segment = make_segmenter({"checkpoint": str(checkpoints["sam3"]), "prompt": "text"})
    assert not segment.wants_points
    frames = _frames(4)
    masks = segment(frames, "person", anchor=2)
    assert masks.shape == (4, 40, 56) and masks.dtype == bool
    assert masks.any()  # the tiny detector's thresholds are 0: its objects reach the mask
    with pytest.raises(ValueError, match="anchor frame 4 outside the chunk of 4 frames"):
        segment(frames, "person", anchor=4)
    assert no_network == []


def test_sam3_point_prompts_follow_the_tracked_hands(checkpoints):
    from ego2robot.models.sam3_video import make_segmenter

    segment = make_segmenter({"checkpoint": str(checkpoints["sam3"]), "prompt": "points"})
    assert segment.wants_points
    frames = _frames(4)
    uv = np.full((4, 21, 2), np.nan)
    uv[1:] = np.array([20.0, 15.0]) + np.random.default_rng(0).uniform(-3, 3, (21, 2))
    clicked, visited = [], []
    add = segment.point_processor.add_inputs_to_inference_session
    propagate = segment.point_model.propagate_in_video_iterator

    def spy_add(session, **kwargs):
        clicked.append(copy.deepcopy(kwargs))  # the processor consumes its lists
        return add(session, **kwargs)

    def spy_propagate(session, **kwargs):
        for output in propagate(session, **kwargs):
            visited.append(output.frame_idx)
            yield output

    segment.point_processor.add_inputs_to_inference_session = spy_add
    segment.point_model.propagate_in_video_iterator = spy_propagate
    masks = segment(frames, "person", anchor=2, points={"right": uv})
    assert masks.shape == (4, 40, 56) and masks.dtype == bool  # the random tracker's masks may well be empty
    (click,) = clicked
    assert click["frame_idx"] == 2 and click["obj_ids"] == [1]  # the anchor is tracked: clicked there, one object
    np.testing.assert_allclose(click["input_points"][0][0], uv[2, [0, 1, 5, 9, 13, 17]])
    assert sorted(set(visited)) == [0, 1, 2, 3]  # propagated forward and backward through the chunk
    # no tracked hand in the chunk: nothing to click on, an empty mask (not an error)
    assert not segment(frames, "person", anchor=2, points={"right": np.full((4, 21, 2), np.nan)}).any()


def test_the_click_frame_is_the_tracked_one_nearest_the_anchor():
    from ego2robot.models.sam3_video import CLICK_KEYPOINTS, prompt_frame

    uv = np.full((9, 21, 2), np.nan)
    uv[[1, 6, 7]] = 10.0
    uv[6, CLICK_KEYPOINTS[2]] = [500.0, 10.0]  # a finger base outside the 40 × 56 image
    start, clicks = prompt_frame({"right": uv}, anchor=5, size=(40, 56))
    assert start == 7 and len(clicks) == 1 and clicks[0].shape == (len(CLICK_KEYPOINTS), 2)
    both = {"right": uv, "left": np.where(np.arange(9)[:, None, None] == 1, 20.0, np.nan) * np.ones((9, 21, 2))}
    assert prompt_frame(both, anchor=5, size=(40, 56))[0] == 1  # the frame with both hands wins
    assert prompt_frame({"right": np.full((9, 21, 2), np.nan)}, 4, (40, 56)) == (None, [])


def test_sam3_chunks_are_merged_like_the_builtins(checkpoints, monkeypatch):
    """The stage feeds the plug-in A.4's overlapping chunks and ORs the overlaps: the
    episode's masks equal the OR of each chunk's masks, post-processing switched off."""
    from ego2robot import config
    from ego2robot.models.sam3_video import make_segmenter
    from ego2robot.visual.masks.postprocess import chunk_ranges
    from ego2robot.visual.masks.stage import segment_episode

    settings = {"checkpoint": str(checkpoints["sam3"]), "prompt": "text"}
    frames = _frames(7)
    params = {
        "segmenter": "sam3",
        "settings": {"sam3": settings},
        "text_prompt": "person",
        "anchor": "middle",
        "chunk_frames": 4,
        "chunk_overlap_frames": 1,
        "postprocess": {
            "max_gap_fill_frames": 0,
            "min_area_ratio": 0.0,
            "median_window_frames": 1,
            "keep_own_pixels": True,
            "close_kernel_px": 1,
            "close_kernel_shape": "ellipse",
            "temporal_close_frames": 0,
        },
        "person_envelope": {**config.load_params()["masks"]["person_envelope"], "enabled": False},
        "calibrate_recorded_hands": None,
    }
    got = segment_episode(frames, {}, np.eye(3), params)
    segment = make_segmenter(settings)
    expected = np.zeros(frames.shape[:3], bool)
    for start, end in chunk_ranges(7, 4, 1):
        expected[start:end] |= segment(frames[start:end], "person", (end - start) // 2)
    assert np.array_equal(got, expected)


@pytest.mark.parametrize("plugin", ["sam3", "depth_anything"])
def test_a_missing_or_wrong_checkpoint_folder_fails_in_one_line(tmp_path, checkpoints, plugin):
    from ego2robot.models.depth_anything import make_depth_model
    from ego2robot.models.sam3_video import make_segmenter

    make = make_segmenter if plugin == "sam3" else make_depth_model
    key = "masks.settings.sam3" if plugin == "sam3" else "depth.settings.depth_anything"
    missing = tmp_path / "not_here"
    with pytest.raises(ConfigError) as error:
        make({"checkpoint": str(missing)})
    message = str(error.value)
    assert "\n" not in message and f"{key}.checkpoint" in message and str(missing) in message
    with pytest.raises(ConfigError, match=f"{key}.checkpoint: no local checkpoint folder given"):
        make({})
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match="holds no config.json"):
        make({"checkpoint": str(empty)})
    other = checkpoints["depth" if plugin == "sam3" else "sam3"]  # a real folder of the other model
    with pytest.raises(ConfigError) as error:
        make({"checkpoint": str(other)})
    assert "\n" not in str(error.value) and str(other) in str(error.value)


def _cuda() -> bool:
    import torch

    return torch.cuda.is_available()


@pytest.mark.skipif(_cuda(), reason="this machine has a CUDA device")
def test_a_gpu_asked_for_without_one_is_a_config_error(checkpoints):
    from ego2robot.models.depth_anything import make_depth_model

    with pytest.raises(ConfigError, match="depth.settings.depth_anything.device: cuda asked for"):
        make_depth_model({"checkpoint": str(checkpoints["depth"]), "device": "cuda"})
    with pytest.raises(ConfigError, match="dtype: expected one of"):
        make_depth_model({"checkpoint": str(checkpoints["depth"]), "dtype": "int8"})


# A stand-in for a ProPainter checkout: the three modules, classes and call signatures the
# adapter uses (as in github.com/sczhou/ProPainter), recording their calls. Its "inpainting"
# paints the region mid-grey, so the copy-back can be checked.
STAND_IN = {
    "model/__init__.py": "",
    "model/modules/__init__.py": "",
    "model/modules/flow_comp_raft.py": """
import torch
CALLS = []
class RAFT_bi:
    def __init__(self, model_path, device):
        self.model_path, self.device = model_path, device
    def __call__(self, frames, iters=20):
        CALLS.append(("raft", tuple(frames.shape), iters))
        b, t, _, h, w = frames.shape
        zeros = torch.zeros(b, t - 1, 2, h, w, device=frames.device)
        return zeros, zeros.clone()
""",
    "model/recurrent_flow_completion.py": """
import torch
from model.modules.flow_comp_raft import CALLS
class RecurrentFlowCompleteNet(torch.nn.Module):
    def __init__(self, model_path=None):
        super().__init__()
        self.model_path = model_path
    def forward_bidirect_flow(self, masked_flows_bi, masks):
        CALLS.append(("complete", tuple(masked_flows_bi[0].shape), tuple(masks.shape)))
        return masked_flows_bi, None
    def combine_flow(self, masked_flows_bi, pred_flows_bi, masks):
        return pred_flows_bi
""",
    "model/propainter.py": """
import torch
from model.modules.flow_comp_raft import CALLS
class InpaintGenerator(torch.nn.Module):
    def __init__(self, init_weights=True, model_path=None):
        super().__init__()
        self.model_path = model_path
    def img_propagation(self, masked_frames, completed_flows, masks, interpolation="nearest"):
        CALLS.append(("propagate", tuple(masked_frames.shape), interpolation))
        return masked_frames, masks
    def forward(self, masked_frames, completed_flows, masks_in, masks_updated, num_local_frames, interpolation="bilinear", t_dilation=2):
        CALLS.append(("transformer", tuple(masked_frames.shape), num_local_frames))
        local = masked_frames[:, :num_local_frames]
        grey = torch.zeros_like(local)
        return torch.where(masks_in[:, :num_local_frames] > 0.5, grey, local)
""",
}


@pytest.fixture(scope="module")
def propainter_checkout(tmp_path_factory):
    root = tmp_path_factory.mktemp("propainter")
    repo, weights = root / "ProPainter", root / "weights"
    for name, text in STAND_IN.items():
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        (repo / name).write_text(text)
    weights.mkdir()
    for name in ("raft-things.pth", "recurrent_flow_completion.pth", "ProPainter.pth"):
        (weights / name).write_bytes(b"stand-in")
    return repo, weights


def test_propainter_adapter_runs_the_checkout_and_copies_back_only_the_region(propainter_checkout):
    import importlib

    from ego2robot.models.propainter import make_inpainter

    repo, weights = propainter_checkout
    settings = {
        "repo": str(repo),
        "weights": str(weights),
        "device": "auto",
        "fp16": True,
        "neighbor_length": 4,
        "ref_stride": 3,
        "subvideo_length": 6,
        "raft_iter": 5,
    }
    inpaint = make_inpainter(settings)
    calls = importlib.import_module("model.modules.flow_comp_raft").CALLS
    calls.clear()
    frames = _frames(9, 30, 45)  # neither side a multiple of 8: padded to 32 × 48 and cropped back
    regions = np.zeros((9, 30, 45), bool)
    regions[:, 10:20, 5:25] = True
    out = inpaint(frames, regions)
    assert out.shape == frames.shape and out.dtype == np.uint8
    assert np.array_equal(out[~regions], frames[~regions])  # outside the region: the input, bit for bit
    assert np.abs(out[regions].astype(int) - 128).max() <= 1  # inside: what the model painted (mid-grey)
    kinds = [c[0] for c in calls]
    assert kinds.index("raft") < kinds.index("complete") < kinds.index("propagate") < kinds.index("transformer")
    assert all(c[2] == 5 for c in calls if c[0] == "raft")  # raft_iter reaches RAFT
    assert all(c[1][-2:] == (32, 48) for c in calls if c[0] == "raft")
    assert [c[2] for c in calls if c[0] == "transformer"][:2] == [3, 5]  # neighbour windows of ±2 frames
    assert sum(1 for c in calls if c[0] == "complete") == 2  # 8 flows in sub-videos of 6


def test_propainter_settings_errors_name_the_key(tmp_path, propainter_checkout):
    from ego2robot.models.propainter import make_inpainter, reference_frames

    repo, weights = propainter_checkout
    with pytest.raises(ConfigError, match=r"inpaint.settings.propainter.repo: not set"):
        make_inpainter({"weights": str(weights)})
    with pytest.raises(ConfigError, match=r"is not a ProPainter checkout \(no model/modules/flow_comp_raft.py\)"):
        make_inpainter({"repo": str(tmp_path), "weights": str(weights)})
    with pytest.raises(ConfigError, match=r"weights: .* has no raft-things.pth"):
        make_inpainter({"repo": str(repo), "weights": str(tmp_path)})
    assert reference_frames(5, [3, 4, 5, 6, 7], 20, 4, -1) == [0, 8, 12, 16]
    assert reference_frames(10, [8, 9, 10, 11, 12], 100, 5, 4) == [0, 5, 15]
    assert reference_frames(2, [0, 1, 2, 3, 4], 9, 3, 2) == []  # its window [0, 5) is all neighbours
