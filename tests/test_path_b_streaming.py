"""Path B streams its video: the ``hands`` stage decodes the raw video once per pass and never
holds it, with exactly the outputs of the in-memory computation, and its memory does not
follow the video's length. Scenes are drawn with numpy (no renderer) and the estimator and
segmenter are small scripted plug-ins, so the module costs a few seconds."""

from __future__ import annotations

import json
import tracemalloc
from importlib.metadata import EntryPoint

import cv2
import numpy as np
import pytest

from ego2robot import config, plugins
from ego2robot.geometry.camera import intrinsics_from_fovy, project
from ego2robot.geometry.ego_motion import estimate_camera_motion
from ego2robot.hands import segmentation, stage
from ego2robot.hands.association import associate, drop_outside_mask
from ego2robot.hands.detection import Detection
from ego2robot.io import video
from ego2robot.sources import video as video_source
from ego2robot.sources.common import write_episode_folder
from ego2robot.visual.masks.postprocess import chunk_ranges
from ego2robot.visual.masks.stage import segment_episode

PARAMS = config.load_params()
FOVY = PARAMS["hands"]["default_fovy_deg"]
SOURCE_SIZE, WORKING_SIZE, FPS = (320, 240), (160, 120), 15.0
K_WORKING = intrinsics_from_fovy(*WORKING_SIZE, FOVY)
DARK = 3  # every DARK-th frame (from 1) hides the right hand under a dark patch: the mask filter drops it
_SHAPE = np.random.default_rng(1).normal(0, 0.025, (21, 3)) * [1, 1, 0.3]


def _hand_cam(side: str, t: int) -> np.ndarray:
    """(21, 3) camera-frame keypoints of a scripted hand at frame t (wrists low in the image)."""
    x = (-0.2 if side == "left" else 0.2) + 0.004 * t
    return _SHAPE - _SHAPE[0] + [x, 0.12 + 0.002 * t, 0.5]


def _frames(n: int) -> list[np.ndarray]:
    """A blurred texture panning 1 px a frame (the camera turns) at the source size, with a
    dark patch over the right hand on every DARK-th frame."""
    width, height = SOURCE_SIZE
    texture = cv2.GaussianBlur(
        np.random.default_rng(0).integers(0, 256, (height, width + n, 3), dtype=np.uint8), (5, 5), 1.5
    )
    scale = SOURCE_SIZE[0] / WORKING_SIZE[0]
    out = []
    for t in range(n):
        frame = np.ascontiguousarray(texture[:, t : t + width])
        if t % DARK == 1:
            u, v = project(_hand_cam("right", t), K_WORKING).mean(axis=0) * scale
            frame[max(0, int(v) - 30) : int(v) + 30, max(0, int(u) - 30) : int(u) + 30] = 0
        out.append(frame)
    return out


class ScriptedHands:
    """Estimator plug-in: both scripted hands projected at the working size with 0.1 px noise,
    frames identified by order (a fresh instance per pass); frame 5 misses the left hand."""

    def __init__(self, settings: dict) -> None:
        self.t = 0

    def __call__(self, rgb: np.ndarray) -> list[Detection]:
        t, self.t = self.t, self.t + 1
        rng = np.random.default_rng(t)
        out = []
        for side in ("left", "right") if t != 5 else ("right",):
            kp = _hand_cam(side, t)
            out.append(Detection(project(kp, K_WORKING) + rng.normal(0, 0.1, (21, 2)), side, 0.9, kp - kp[0]))
        return out


class NoHands:
    def __init__(self, settings: dict) -> None:
        pass

    def __call__(self, rgb: np.ndarray) -> list[Detection]:
        return []


class BrightSegmenter:
    """Segmenter plug-in whose masks depend on the chunk it is given: the pixels brighter than
    a tenth of the chunk's anchor frame's mean grey level."""

    def __init__(self, settings: dict) -> None:
        pass

    def __call__(self, frames: np.ndarray, prompt: str, anchor: int) -> np.ndarray:
        return frames.mean(axis=-1) > 0.1 * frames[anchor].mean()


@pytest.fixture
def plugins_registered(monkeypatch):
    real = plugins.entry_points
    module = __name__
    extra = {
        "ego2robot.hand_estimators": [
            EntryPoint("scripted", f"{module}:ScriptedHands", "ego2robot.hand_estimators"),
            EntryPoint("nohands", f"{module}:NoHands", "ego2robot.hand_estimators"),
        ],
        "ego2robot.segmenters": [EntryPoint("bright", f"{module}:BrightSegmenter", "ego2robot.segmenters")],
    }
    monkeypatch.setattr(plugins, "entry_points", lambda group=None: list(real(group=group)) + extra.get(group, []))


def test_frame_chunks_are_the_slices_of_one_pass():
    frames = np.random.default_rng(0).integers(0, 256, (23, 4, 6, 3), dtype=np.uint8)
    for ranges in (chunk_ranges(23, 7, 3), [(0, 5), (2, 5), (9, 12), (20, 23)]):
        got = list(stage.frame_chunks(iter(frames), ranges))
        assert [s for s, _ in got] == [s for s, _ in ranges]
        for (start, end), (_, chunk) in zip(ranges, got):
            assert np.array_equal(chunk, frames[start:end])
    with pytest.raises(ValueError, match="end at 23"):
        list(stage.frame_chunks(iter(frames), [(20, 25)]))


def test_streamed_hands_stage_equals_the_in_memory_computation(tmp_path, plugins_registered, monkeypatch):
    """run_hands (four decodes: estimator, mask chunks, camera, episode video) against the
    pre-streaming computation on the whole clip in memory: the resized stack, A.4 masks by
    segment_episode, stacked person masks, estimate_camera_motion on arrays. Then the VLM
    segmentation's frames against indexing the decoded episode video."""
    videos = tmp_path / "videos"
    videos.mkdir()
    video.write_video(videos / "clip.mp4", _frames(30), FPS)
    cfg = {"adapter": "video", "path": str(videos), "max_side_px": WORKING_SIZE[0], "max_duration_s": 4 / 3}
    hands = {
        **PARAMS["hands"],
        "estimator": "scripted",
        "temporal": {**PARAMS["hands"]["temporal"], "max_iterations": 5},
    }
    masks_params = {**PARAMS["masks"], "segmenter": "bright", "chunk_frames": 8, "chunk_overlap_frames": 3}
    meta = stage.run_hands("my", "clip", cfg, hands, tmp_path / "streamed", masks_params)

    # the in-memory reference
    frames = np.stack(
        [cv2.resize(f, WORKING_SIZE, interpolation=cv2.INTER_AREA) for f in video.read_frames(videos / "clip.mp4")[:20]]
    )
    stacked, fps, K = video_source.read_video(cfg, videos / "clip.mp4", FOVY)
    assert np.array_equal(stacked, frames) and fps == FPS and np.array_equal(K, K_WORKING)
    detections, size = stage.detect_hands(iter(frames), hands)
    # the filter's segmentation: without the temporal close (a hidden hand is not on the person
    # because the frames around it are)
    filter_params = {**masks_params, "postprocess": {**masks_params["postprocess"], "temporal_close_frames": 0}}
    masks = segment_episode(
        frames, stage._first_lift(associate(detections, None, stage.hands_settings(hands).labels), K), K, filter_params
    )
    detections = [drop_outside_mask(d, masks[t], hands["mask_drop_fraction"]) for t, d in enumerate(detections)]
    tracks = stage.tracks_from_detections(detections, None, size, K, hands)
    person = stage.person_masks(tracks, frames.shape[1:3])
    T_world_cam = estimate_camera_motion(
        frames, np.stack([person(t) for t in range(len(frames))]), K, tracks["left"]["keypoints"][:, 0]
    )
    write_episode_folder(
        tmp_path / "reference",
        meta,
        iter(frames),
        T_world_cam,
        {s: t["keypoints"] for s, t in tracks.items()},
        {s: t["valid"] for s, t in tracks.items()},
        {s: t["confidence"] for s, t in tracks.items()},
    )

    streamed = json.loads((tmp_path / "streamed/episode.json").read_text())
    assert (streamed["num_frames"], streamed["width"], streamed["height"], streamed["hands"]) == (
        20,
        160,
        120,
        ["left", "right"],
    )
    assert np.array_equal(streamed["K"], K_WORKING) and streamed["camera_motion"] == "estimated"
    for name in ("episode.json", "hands.parquet", "camera.parquet", "rgb.mp4"):
        assert (tmp_path / "streamed" / name).read_bytes() == (tmp_path / "reference" / name).read_bytes(), name
    assert np.array_equal(
        video.read_frames(tmp_path / "streamed/rgb.mp4"), video.read_frames(tmp_path / "reference/rgb.mp4")
    )
    # what was compared is not trivial: the filter dropped the hidden hand, the camera turned
    assert not tracks["right"]["valid"][1::DARK].any() and tracks["right"]["valid"][::DARK].all()
    assert np.degrees(np.arccos((np.trace(T_world_cam[-1, :3, :3]) - 1) / 2)) > 2.0

    # A.2: the frames sent per clip (20 fps over 0.5 s clips of a 1.33 s video at 15 fps: frames repeat)
    from ego2robot.vlm import client as vlm_client

    sent: list[list[np.ndarray]] = []

    class Recorder:
        def __init__(self, settings) -> None:  # noqa: ANN001
            pass

        def ask(self, prompt, images, parse):  # noqa: ANN001
            sent.append(images)
            return []  # no subtask: only the frames sent are checked

    monkeypatch.setattr(vlm_client, "ChatClient", Recorder)
    segment = {**PARAMS["segment"], "method": "vlm", "presplit_s": 0.5}
    vlm = {**PARAMS["vlm"], "endpoint": "http://unused", "sample_fps": 20.0, "max_image_side_px": 64}
    segmentation.run_segment(
        tmp_path / "streamed", tmp_path / "segments.json", segment, vlm, config.grasp_params(config.load_params())
    )
    decoded = video.read_frames(tmp_path / "streamed/rgb.mp4")
    duration = 20 / FPS
    expected = [
        [vlm_client.downscale(decoded[min(int(s * FPS), 19)], 64) for s in np.arange(a, min(a + 0.5, duration), 1 / 20)]
        for a in np.arange(0, duration, 0.5)
    ]
    assert [len(clip) for clip in sent] == [len(clip) for clip in expected] == [10, 10, 7]
    assert all(np.array_equal(x, y) for got, want in zip(sent, expected) for x, y in zip(got, want))


def test_memory_does_not_follow_the_video_length(tmp_path, plugins_registered):
    """Peak memory of the hands stage (numpy's allocations, which every frame buffer is) on a
    160-frame video: under 30 frames' worth, where holding the video takes 160 (and the
    pre-streaming code peaked at 320: the list and the stack of frames, their grey frames, the
    person masks). Measured: 1.9 MB, 11 frames' worth, against 55 MB before."""
    import scipy.signal  # noqa: F401  (imported by the stage on first use: not the video's memory)

    width, height, n = 320, 180, 160
    videos = tmp_path / "videos"
    videos.mkdir()
    hands = {**PARAMS["hands"], "estimator": "nohands"}
    for name, length in (("short", 10), ("long", n)):
        video.write_video(
            videos / f"{name}.mp4",
            (np.full((height, width, 3), 60 + t % 120, np.uint8) for t in range(length)),
            30.0,
            codec="mpeg4",
        )
    cfg = {"adapter": "video", "path": str(videos)}
    # a short video first: what is allocated once on first use (~20 MB in the writer's path) is not the video's
    stage.run_hands("my", "short", cfg, hands, tmp_path / "short", PARAMS["masks"])
    tracemalloc.start()
    try:
        meta = stage.run_hands("my", "long", cfg, hands, tmp_path / "hands", PARAMS["masks"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert meta.num_frames == n
    frame_bytes = width * height * 3
    assert peak < 30 * frame_bytes, f"peak {peak / 1e6:.1f} MB = {peak / frame_bytes:.0f} frames"


def test_the_mask_filter_segments_at_its_coarser_working_size():
    """hands.mask_filter_max_side_px caps the built-in segmenter's working size for A.1's
    mask filter only, and the temporal close is off there; a smaller size already set and a
    plug-in's settings are kept."""
    masks = PARAMS["masks"]
    cap = PARAMS["hands"]["mask_filter_max_side_px"]
    assert cap < masks["settings"]["builtin"]["max_side_px"]
    coarse = config.mask_filter_params(masks, cap)
    assert coarse["settings"]["builtin"]["max_side_px"] == cap
    assert masks["settings"]["builtin"]["max_side_px"] != cap  # the caller's section is not changed
    assert {k: v for k, v in coarse["settings"]["builtin"].items() if k != "max_side_px"} == {
        k: v for k, v in masks["settings"]["builtin"].items() if k != "max_side_px"
    }
    assert masks["postprocess"]["temporal_close_frames"] > 0 and coarse["postprocess"]["temporal_close_frames"] == 0
    assert {k: v for k, v in coarse["postprocess"].items() if k != "temporal_close_frames"} == {
        k: v for k, v in masks["postprocess"].items() if k != "temporal_close_frames"
    }
    small = {**masks, "settings": {"builtin": {"max_side_px": 100}, "sam3": {"model_dir": "m"}}}
    assert config.mask_filter_params(small, cap)["settings"] == {
        "builtin": {"max_side_px": 100},
        "sam3": {"model_dir": "m"},
    }
