"""The visual stages' plug-in paths and sensor depth: a registered segmenter gets the A.4
chunks, prompt and anchor; a missing one is a named error; sensor depth is used as is."""

from __future__ import annotations

import json
from importlib.metadata import EntryPoint

import numpy as np
import pytest

from ego2robot import config, plugins
from ego2robot.errors import ConfigError
from ego2robot.io import visual as visual_io
from ego2robot.visual import depth_stage
from ego2robot.visual.masks import stage as masks_stage

PARAMS = config.load_params()


class RecordingSegmenter:
    calls: list[tuple[int, str, int]] = []

    def __init__(self, settings: dict) -> None:
        self.settings = settings

    def __call__(self, frames: np.ndarray, prompt: str, anchor: int) -> np.ndarray:
        RecordingSegmenter.calls.append((len(frames), prompt, anchor))
        masks = np.zeros(frames.shape[:3], bool)
        masks[:, 2:6, 2:6] = True
        return masks


def _register(monkeypatch, group: str, name: str, target: str) -> None:
    real = plugins.entry_points

    def fake(group=None):  # noqa: ANN001 (mirrors importlib.metadata.entry_points)
        found = list(real(group=group))
        if group == group_name:
            found.append(EntryPoint(name, target, group))
        return found

    group_name = group
    monkeypatch.setattr(plugins, "entry_points", fake)


def test_segmenter_plugin_gets_chunks_prompt_and_middle_anchor(monkeypatch):
    _register(monkeypatch, "ego2robot.segmenters", "recorder", "tests.test_visual_stage:RecordingSegmenter")
    RecordingSegmenter.calls = []
    params = {**PARAMS["masks"], "segmenter": "recorder", "chunk_frames": 40, "chunk_overlap_frames": 10}
    frames = np.zeros((100, 12, 16, 3), np.uint8)
    masks = masks_stage.segment_episode(frames, {}, np.eye(3), params)
    # chunks [0, 40), [30, 70), [60, 100); the prompt is "person"; the anchor the middle frame
    assert RecordingSegmenter.calls == [(40, "person", 20), (40, "person", 20), (40, "person", 20)]
    assert masks.shape == (100, 12, 16) and masks[:, 3, 3].all() and not masks[:, 10, 10].any()


def test_missing_segmenter_plugin_names_the_key():
    params = {**PARAMS["masks"], "segmenter": "no_such_segmenter"}
    with pytest.raises(ConfigError, match="masks.segmenter.*no_such_segmenter"):
        masks_stage.segment_episode(np.zeros((3, 8, 8, 3), np.uint8), {}, np.eye(3), params)


def test_sensor_depth_is_used_when_the_episode_has_it(tmp_path):
    from ego2robot.io.episode import write_npz

    folder = tmp_path / "episode"
    folder.mkdir()
    meta = {
        "source": "s",
        "episode": "e",
        "fps": 10.0,
        "width": 8,
        "height": 6,
        "num_frames": 2,
        "instruction": "",
        "hands": ["right"],
        "K": [[10, 0, 3.5], [0, 10, 2.5], [0, 0, 1]],
        "has_sensor_depth": True,
    }
    (folder / "episode.json").write_text(json.dumps(meta))
    depth = np.full((2, 6, 8), 0.8, np.float32)
    depth[0, 0, 0] = 0.0  # no reading
    write_npz(folder / "depth.npz", depth=depth)
    result = depth_stage.run_depth(
        folder, tmp_path / "unused.parquet", tmp_path / "unused.npz", tmp_path / "out.npz", PARAMS["depth"]
    )
    assert result.kind == "sensor"
    stored = visual_io.read_depth(tmp_path / "out.npz")
    assert np.isinf(stored.depth[0, 0, 0]) and np.allclose(stored.depth[1], 0.8, atol=1e-3)


def test_scene_depth_under_the_gripper_matches_the_full_plane():
    from ego2robot.geometry.camera import look_at_rotation
    from ego2robot.geometry.plane import plane_depth

    K = np.array([[120.0, 0, 63.5], [0, 120.0, 47.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 1.3]
    T[:3, :3] = look_at_rotation(np.array([0.6, 0.1, 0.75]) - T[:3, 3])
    plane = visual_io.SceneDepth("plane", normal=np.array([0, 0, 1.0]), offset=0.75)
    where = np.zeros((96, 128), bool)
    where[40:60, 50:90] = True
    full = plane_depth(plane.normal, plane.offset, K, T, 128, 96)
    under = plane.under(0, K, T, where)
    assert np.allclose(under[where], full[where]) and np.isinf(under[~where]).all()
