"""EgoVerse adapter against stores built here from the format facts (GaTech-RL2/EgoVerse
CONTRIBUTING_DATA.md, zarr_writer.py) with the zarr v3 API: JPEG frames, wxyz head poses,
padded arrays, JSON annotations, each keypoint vintage and missing-hand marker."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
import zarr
from zarr.core.dtype import VariableLengthBytes

from ego2robot.action.stage import run as action_stage
from ego2robot.errors import EmptySourceError, InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.video import read_frames
from ego2robot.sources import egoverse
from ego2robot.sources import list_episodes as list_source

REPO = Path(__file__).resolve().parents[1]
HASH = "2026-01-12-03-47-29-664000"
N = 12  # frames; stored arrays are padded to 100 as the official writer does
W, H = 64, 48

# Our order (OpenPose/MANO) and Aria's raw layout, by anatomical name.
OPENPOSE = ["wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip"] + [
    f"{finger}_{joint}" for finger in ("index", "middle", "ring", "little") for joint in ("mcp", "pip", "dip", "tip")
]
ARIA = (
    ["thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip", "wrist", "thumb_mcp", "thumb_ip"]
    + [f"{finger}_{joint}" for finger in ("index", "middle", "ring", "little") for joint in ("mcp", "pip", "dip")]
    + ["palm"]
)


def _hand_cam(t: int, side: str) -> np.ndarray:
    """(21, 3) a hand in OpenPose order in the camera frame, ~0.4 m ahead, fingers up
    (−y), thumb closing on the index over time."""
    sign = 1.0 if side == "right" else -1.0
    points = {"wrist": (0.0, 0.0, 0.0)}
    close = 0.02 * t / N
    for k, joint in enumerate(("cmc", "mcp", "ip", "tip")):
        points[f"thumb_{joint}"] = (0.02 + 0.012 * k - close * k / 3, -0.02 - 0.015 * k, 0.005 * k)
    for finger, x in (("index", 0.02), ("middle", 0.0), ("ring", -0.02), ("little", -0.035)):
        for k, joint in enumerate(("mcp", "pip", "dip", "tip")):
            points[f"{finger}_{joint}"] = (x, -0.08 - 0.025 * k, 0.003 * k)
    local = np.array([points[name] for name in OPENPOSE]) * [sign, 1, 1]
    return local + [sign * 0.08 + 0.005 * t, 0.05, 0.4]


def _rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _head(t: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the camera-to-world pose at frame t: looking down 30°, drifting along x."""
    return _rotation_x(-np.pi / 6 + 0.01 * t), np.array([0.01 * t, 0.2, 1.4])


def _wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrix → unit quaternion [w, x, y, z] (R has trace > −1 here)."""
    w = np.sqrt(1.0 + np.trace(R)) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])


def _world(side: str) -> np.ndarray:
    """(N, 21, 3) world keypoints in OpenPose order."""
    return np.stack([_hand_cam(t, side) @ _head(t)[0].T + _head(t)[1] for t in range(N)])


def _stored(points: np.ndarray, order: str) -> np.ndarray:
    """(N, 63) keypoints of one vintage from OpenPose-ordered points."""
    if order in ("mano", "mediapipe"):
        return points.reshape(len(points), 63)
    named = {name: points[:, k] for k, name in enumerate(OPENPOSE)}
    named["palm"] = points[:, [0, 5, 9, 13, 17]].mean(axis=1)
    return np.stack([named[name] for name in ARIA], axis=1).reshape(len(points), 63)


def _jpegs(n: int, size: tuple[int, int]) -> np.ndarray:
    """JPEG bytes per frame: red top half, blue bottom half (catches a BGR/RGB swap)."""
    out = np.empty(n, dtype=object)
    for t in range(n):
        rgb = np.zeros((size[1], size[0], 3), np.uint8)
        rgb[: size[1] // 2, :, 0] = 220
        rgb[size[1] // 2 :, :, 2] = 220
        rgb[:, : 1 + t % size[0], 1] = 90
        out[t] = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()
    return out


def _bytes_array(group, key: str, values: list[bytes] | np.ndarray, chunks: int | None = None) -> None:
    data = np.empty(len(values), dtype=object)
    data[:] = list(values)
    array = group.create_array(
        key, shape=(len(values),), chunks=(chunks or max(1, len(values)),), dtype=VariableLengthBytes()
    )
    if len(values):
        array[:] = data


def _padded(a: np.ndarray, rows: int = 100) -> np.ndarray:
    return np.concatenate([a, np.zeros((rows - len(a), *a.shape[1:]), a.dtype)])


def build_store(
    root: Path,
    name: str = HASH,
    *,
    order: str = "mano",
    attrs: dict | None = None,
    size: tuple[int, int] = (W, H),
    annotations: list[dict] | None = None,
    sides=("left", "right"),
    edit=None,
    timestamps_fps: float = 30.0,
) -> Path:
    """An EgoVerse store: ``images.front_1`` JPEGs (the last frame repeated as padding),
    keypoints of ``order`` and head poses zero-padded to 100 rows, ``obs_rgb_timestamps_ns``,
    optional ``annotations``; ``edit(arrays)`` may damage the arrays before writing."""
    path = root / f"{name}.zarr"
    group = zarr.open_group(str(path), mode="w", zarr_format=3)
    jpegs = _jpegs(N, size)
    _bytes_array(group, "images.front_1", list(jpegs) + [jpegs[-1]] * (100 - N), chunks=1)
    head = np.stack([np.concatenate([_head(t)[1], _wxyz(_head(t)[0])]) for t in range(N)])
    arrays = {
        "obs_head_pose": head,
        "obs_rgb_timestamps_ns": 1_768_189_649_664_000_000
        + np.round(np.arange(N) * 1e9 / timestamps_fps).astype(np.int64),
    }
    for side in sides:
        arrays[f"{side}.obs_keypoints"] = _stored(_world(side), order)
    if edit:
        edit(arrays)
    for key, value in arrays.items():
        group.create_array(key, data=_padded(np.asarray(value)), chunks=(100, *np.shape(value)[1:]))
    if annotations is not None:
        _bytes_array(group, "annotations", [json.dumps(a).encode() for a in annotations])
    group.attrs.update({"total_frames": N, "fps": 30, "task_name": "pick_place", **(attrs or {})})
    return path


def K_of(fx, fy, cx, cy) -> np.ndarray:
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


K_TRUE = K_of(40.0, 40.0, 31.5, 23.5)
CURRENT = {
    "embodiment": "human_bimanual",
    "schema_version": "v3.1",
    "intrinsics": {"front_1": np.hstack([K_TRUE, np.zeros((3, 1))]).tolist()},
}
ARIA_OLD = {"embodiment": "aria_bimanual"}
MECKA = {"embodiment": "MECKA_BIMANUAL"}


def _cfg(root: Path, **extra) -> dict:
    return {"adapter": "egoverse", "path": str(root), "enabled": True, "speed_factor": 0.45, **extra}


def _hands(out: Path) -> tuple[episode_io.EpisodeMeta, dict]:
    meta = episode_io.read_meta(out)
    table = tables.read_table(out / "hands.parquet", tables.HANDS_SCHEMA)
    return meta, {side: tables.hand_arrays(table, side, meta.num_frames) for side in meta.hands}


def _expected_cam(side: str) -> np.ndarray:
    """The written world keypoints through the written head pose: R^T (p − t)."""
    return np.stack([(_world(side)[t] - _head(t)[1]) @ _head(t)[0] for t in range(N)])


ACTION = yaml.safe_load((REPO / "params.yaml").read_text())["action"]


@pytest.mark.parametrize(
    "attrs, order, size, intrinsics_from, K",
    [
        (CURRENT, "mano", (W, H), "attrs.intrinsics.front_1", K_TRUE),
        (ARIA_OLD, "aria", (W, H), "constants.aria", None),
        (MECKA, "mediapipe", (64, 36), "constants.mecka", None),
    ],
)
def test_each_vintage_goes_through_ingest_and_the_action_stage(
    tmp_path, monkeypatch, attrs, order, size, intrinsics_from, K
):
    build_store(tmp_path / "ev", order=order, attrs=attrs, size=size)
    cfg = _cfg(tmp_path / "ev")
    assert egoverse.list_episodes(cfg) == [HASH]
    seen = {}
    write = egoverse.write_episode_folder

    def spy(out_dir, meta, video, *args, **kwargs):
        seen["streamed"] = isinstance(video, Iterator)
        write(out_dir, meta, video, *args, **kwargs)

    monkeypatch.setattr(egoverse, "write_episode_folder", spy)
    out = tmp_path / "out" / HASH
    egoverse.ingest(cfg, "ev", HASH, out)
    assert seen["streamed"]  # frames handed over one at a time, never as one array
    meta, hands = _hands(out)
    assert (meta.num_frames, meta.width, meta.height, meta.fps) == (N, *size, 30.0)  # padding past total_frames dropped
    assert meta.provenance["keypoint_order"] == order and meta.provenance["intrinsics_from"] == intrinsics_from
    assert meta.instruction == "pick place" and meta.hands == ["left", "right"]
    if K is None:  # the official constants, rescaled to the frames (0.1× for both)
        fx, fy, cx, cy = egoverse.CONSTANT_INTRINSICS[order if order == "aria" else "mecka"][0]
        K = K_of(fx / 10, fy / 10, (cx + 0.5) / 10 - 0.5, (cy + 0.5) / 10 - 0.5)
    np.testing.assert_allclose(meta.intrinsics, K, atol=1e-9)
    for side in ("left", "right"):
        assert hands[side]["valid"].all()
        expected = _expected_cam(side)
        if order == "aria":  # Aria has no thumb CMC: estimated half-way from the wrist to the thumb MCP
            expected[:, 1] = (expected[:, 0] + expected[:, 2]) / 2
        np.testing.assert_allclose(hands[side]["keypoints"], expected, atol=1e-3)
    rgb = read_frames(out / "rgb.mp4").astype(float)  # JPEG decoded to RGB, not BGR
    assert rgb[:, : size[1] // 3, :, 0].mean() > 150 > rgb[:, : size[1] // 3, :, 2].mean() + 100
    action_stage(out, tmp_path / "gripper.parquet", ACTION)
    gripper = tables.read_table(tmp_path / "gripper.parquet", tables.GRIPPER_SCHEMA)
    for side in ("left", "right"):
        arrays = tables.gripper_arrays(gripper, side)
        assert len(arrays["frame"]) == N and arrays["valid"].all()


def test_annotated_spans_become_episodes_with_their_texts_and_frame_ranges(tmp_path):
    spans = [
        {"text": "reach for the cup", "start_idx": 0, "end_idx": 5},
        {"text": "lift the cup", "start_idx": 5, "end_idx": 12},
        {"text": " look around ", "start_idx": 3, "end_idx": 9},
    ]
    build_store(tmp_path / "ev", attrs=CURRENT, annotations=spans)
    cfg = _cfg(tmp_path / "ev")
    ids = egoverse.list_episodes(cfg)
    assert ids == [f"{HASH}--seg000", f"{HASH}--seg001", f"{HASH}--seg002"]
    assert all(files for files in egoverse.episode_files(cfg).values())
    for episode, span in zip(ids, spans):
        out = tmp_path / "out" / episode
        egoverse.ingest(cfg, "ev", episode, out)
        meta, hands = _hands(out)
        start, end = span["start_idx"], span["end_idx"]  # end exclusive
        assert meta.instruction == span["text"].strip() and meta.num_frames == end - start
        assert meta.provenance["frame_range"] == [start, end]
        np.testing.assert_allclose(hands["right"]["keypoints"], _expected_cam("right")[start:end], atol=1e-3)
    # the older inclusive reading, as an option: one frame more, and the last span overruns
    with pytest.raises(InputError, match=r"'annotations'\[1\] spans frames \[5, 13\) outside \[0, 12\)"):
        egoverse.ingest(_cfg(tmp_path / "ev", annotation_end="inclusive"), "ev", f"{HASH}--seg000", tmp_path / "x")
    assert egoverse.list_episodes(_cfg(tmp_path / "ev", annotation_end="inclusive")) == [
        HASH
    ]  # listed whole, its job says why


def test_a_store_without_annotations_is_one_episode(tmp_path):
    build_store(tmp_path / "ev", attrs=CURRENT, annotations=[])  # an empty (0,) annotations array
    cfg = _cfg(tmp_path / "ev")
    assert egoverse.list_episodes(cfg) == [HASH]
    egoverse.ingest(cfg, "ev", HASH, tmp_path / "out")
    meta = episode_io.read_meta(tmp_path / "out")
    assert meta.instruction == "pick place" and meta.provenance["frame_range"] == [0, N]  # task_name read as words
    whole = egoverse.Segment(None, 0, N, "")
    assert egoverse._instruction(whole, {"task_name": "x", "task_description": "fold the towel"}) == "fold the towel"


def test_missing_hand_markers_are_invalid_frames(tmp_path):
    def damage(arrays):
        right = arrays["right.obs_keypoints"]
        right[2] = 0.0  # Mecka: zeros
        right[3] = 1e9  # Aria's sentinel
        right[4, :5] = np.nan  # NaN ...
        arrays["right.obs_frame_valid"] = np.array([t not in (4, 5) for t in range(N)])  # ... and the flag (5: finite)
        arrays["left.obs_keypoints"][:] = 0.0  # the left hand never seen

    build_store(tmp_path / "ev", attrs=CURRENT, edit=damage, timestamps_fps=15.0)
    egoverse.ingest(_cfg(tmp_path / "ev"), "ev", HASH, tmp_path / "out")
    meta, hands = _hands(tmp_path / "out")
    assert meta.hands == ["right"]
    assert np.flatnonzero(~hands["right"]["valid"]).tolist() == [2, 3, 4, 5]
    # fps 30 declared, the timestamps say 15: the measurement wins, both recorded
    assert meta.fps == pytest.approx(15.0) and meta.provenance["declared_fps"] == 30


def test_nested_folders_are_walked_and_a_broken_store_fails_its_own_job(tmp_path):
    root = tmp_path / "ev"
    build_store(root / "lab_a" / "day1", attrs=CURRENT)
    (root / "broken.zarr").mkdir(parents=True)
    (root / "broken.zarr" / "zarr.json").write_text("{not json")
    cfg = _cfg(root)
    assert egoverse.list_episodes(cfg) == ["broken", f"lab_a--day1--{HASH}"]
    files = egoverse.episode_files(cfg)[f"lab_a--day1--{HASH}"]
    assert root / "lab_a" / "day1" / f"{HASH}.zarr" / "zarr.json" in files
    with pytest.raises(InputError, match="broken.zarr: not a readable Zarr v3 store") as err:
        egoverse.ingest(cfg, "ev", "broken", tmp_path / "out")
    assert "\n" not in str(err.value)


def _opengl_quats() -> np.ndarray:
    return np.stack([_wxyz(_head(t)[0] @ np.diag([1.0, -1.0, -1.0])) for t in range(N)])


@pytest.mark.parametrize(
    "edit, attrs, message",
    [
        (
            lambda a: a["obs_head_pose"].__setitem__((3, slice(3, 7)), 0.0),
            CURRENT,
            r"'obs_head_pose' holds zero quaternions \(frame 3\)",
        ),
        (
            lambda a: a["obs_head_pose"].__setitem__((slice(None), slice(3, 7)), _opengl_quats()),
            CURRENT,
            "the hand keypoints lie behind the camera",
        ),  # OpenGL camera axes (y up, looking along −z)
        (lambda a: a.pop("obs_head_pose"), CURRENT, "missing key 'obs_head_pose'"),
        (None, {"embodiment": "SCALE_BIMANUAL"}, "cannot tell the keypoint order of embodiment 'SCALE_BIMANUAL'"),
        (None, {"embodiment": "human_bimanual"}, "no intrinsics: no attribute 'intrinsics' or 'calibration'"),
    ],
)
def test_a_bad_store_is_one_line_naming_it(tmp_path, edit, attrs, message):
    path = build_store(tmp_path / "ev", attrs=attrs, edit=edit)
    with pytest.raises(InputError, match=message) as err:
        egoverse.ingest(_cfg(tmp_path / "ev"), "ev", HASH, tmp_path / "out")
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()


def test_the_legacy_lerobot_export_is_refused_with_the_reason(tmp_path):
    root = tmp_path / "ev"
    (root / "meta").mkdir(parents=True)
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "meta" / "info.json").write_text(json.dumps({"features": {"observations.state.ee_pose": {}}}))
    with pytest.raises(InputError, match="no hand keypoints .* no camera intrinsics and no head pose") as err:
        egoverse.list_episodes(_cfg(root))
    assert str(err.value).startswith(str(root / "meta" / "info.json")) and "\n" not in str(err.value)


def test_an_empty_source_names_the_layouts_looked_for(tmp_path):
    (tmp_path / "ev").mkdir()
    with pytest.raises(EmptySourceError) as err:
        list_source("ev", _cfg(tmp_path / "ev"))
    assert err.value.layouts == egoverse.LAYOUTS and "<episode_hash>.zarr" in str(err.value)
    assert list_source("ev", _cfg(tmp_path / "ev", allow_empty=True)) == []


def test_fps_rule():
    stamps = lambda fps: np.round(np.arange(10) * 1e9 / fps).astype(np.int64)  # noqa: E731
    assert egoverse.resolve_fps(30, stamps(30.0))[0] == 30.0
    assert egoverse.resolve_fps(30, stamps(29.97))[0] == 30.0  # within 1 %: the declared rate
    assert egoverse.resolve_fps(30, stamps(60.0))[0] == pytest.approx(60.0)
    assert egoverse.resolve_fps(None, stamps(15.0))[0] == pytest.approx(15.0)
    assert egoverse.resolve_fps(30, None) == (30.0, None)
    with pytest.raises(ValueError, match="no usable fps"):
        egoverse.resolve_fps(None, None)


def test_keypoint_order_rule():
    order = lambda attrs, **cfg: egoverse.keypoint_order(Path("x.zarr"), cfg, attrs)[0]  # noqa: E731
    assert order({"embodiment": "aria_bimanual"}) == "aria"
    assert order({"embodiment": "aria_bimanual", "schema_version": "v3.0"}) == "mano"
    assert order({"embodiment": "human_right_arm"}) == "mano"
    assert order({"embodiment": "MECKA_BIMANUAL"}) == "mediapipe"
    assert order({"embodiment": "SCALE_BIMANUAL"}, keypoint_order="mediapipe") == "mediapipe"


def test_aria_conversion_puts_every_tracked_point_in_its_slot():
    points = np.arange(21 * 3, dtype=float).reshape(1, 21, 3)  # OpenPose order, distinct points
    converted = egoverse.to_openpose(_stored(points, "aria").reshape(1, 21, 3), "aria")
    kept = [k for k in range(21) if k not in egoverse.ARIA_ESTIMATED_SLOTS]
    np.testing.assert_array_equal(converted[:, kept], points[:, kept])
    np.testing.assert_allclose(converted[0, 1], (points[0, 0] + points[0, 2]) / 2)


def test_intrinsics_sources_in_order():
    path = Path("x.zarr")
    K34 = np.hstack([K_TRUE, np.zeros((3, 1))]).tolist()
    calib = {
        "reference_frame": "camera:front_1",
        "cameras": {"front_1": {"K": (K_TRUE * [[2], [2], [1]]).tolist(), "resolution": [128, 96]}},
    }
    resolve = lambda attrs, size=(W, H): egoverse.resolve_intrinsics(path, attrs, size)  # noqa: E731
    K, where = resolve({"intrinsics": {"front_1": K34}, "calibration": calib})
    assert where == "attrs.intrinsics.front_1"
    np.testing.assert_allclose(K, K_TRUE)
    K, where = resolve({"calibration": calib})  # at 128x96, rescaled to the 64x48 frames
    assert where == "attrs.calibration.cameras.front_1"
    np.testing.assert_allclose(K, K_of(40, 40, 31.25, 23.25))  # c′ = s (c + ½) − ½
    K, where = resolve({"intrinsics": json.dumps({"front_1": K34})})  # a JSON string is read too
    np.testing.assert_allclose(K, K_TRUE)
    K, where = resolve({"embodiment": "aria_bimanual"}, (320, 240))
    assert where == "constants.aria"
    np.testing.assert_allclose(K[0, 0], 266.5086 / 2)
    with pytest.raises(InputError, match="another aspect ratio"):
        resolve({"embodiment": "aria_bimanual"}, (640, 360))
    with pytest.raises(InputError, match="unrectified"):
        resolve({"calibration": {"cameras": {"front_1": {"K": K34, "rectified": False, "model": "OPENCV"}}}})
