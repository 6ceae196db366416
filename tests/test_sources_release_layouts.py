"""EgoDex and VITRA as their releases lay them out, with fixtures written here from the
format facts (h5py, numpy, PyAV), not through this package's writers: the EgoDex release
layout with parts and the flat one, Apple's instruction rule, an MPEG-4 Part 2 video,
empty roots, and a VITRA-1M tree with an Ego4D dataset that needs undistorted videos."""

from __future__ import annotations

from pathlib import Path

import av
import h5py
import numpy as np
import pytest

from ego2robot import sources
from ego2robot.errors import ConfigError, EmptySourceError, InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.video import read_frames
from ego2robot.sources import egodex, vitra

N = 8  # frames per fixture episode

# The release's 21 hand joints per side, in OpenPose order (wrist, thumb CMC→tip, fingers MCP→tip).
EGODEX_HAND = ["Hand", "ThumbKnuckle", "ThumbIntermediateBase", "ThumbIntermediateTip", "ThumbTip"] + [
    f"{finger}Finger{joint}"
    for finger in ("Index", "Middle", "Ring", "Little")
    for joint in ("Knuckle", "IntermediateBase", "IntermediateTip", "Tip")
]


def _video(path: Path, width: int, height: int, codec: str = "mpeg4", n: int = N, fps: int = 30) -> Path:
    """A tiny video written with PyAV: ``mpeg4`` is MPEG-4 Part 2, tagged ``mp4v`` in MP4."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w", format="mp4") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for t in range(n):
            image = np.full((height, width, 3), 20 + 25 * t, np.uint8)
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
        container.mux(stream.encode())
    return path


def _egodex_file(path: Path, attrs: dict, *, width: int = 64, height: int = 36) -> np.ndarray:
    """One EgoDex ``.hdf5`` as the release has it: float32 (T,4,4) ``transforms/*`` in the
    ARKit world (+y up), the camera camera-to-world with OpenCV axes, ``camera/intrinsic``
    at the video size, per-joint ``confidences/*``; body joints and metacarpals too (the
    adapter must skip them). Returns the right hand's expected (T,21,3) camera keypoints."""
    path.parent.mkdir(parents=True, exist_ok=True)
    eye = np.tile(np.eye(4, dtype=np.float32), (N, 1, 1))
    head = np.array([0.1, 1.5, -0.2], np.float32)
    camera = eye.copy()
    camera[:, :3, 3] = head  # looking along world +z, y down: hands 0.4 m ahead are at z > 0
    expected = {}
    with h5py.File(path, "w") as h5:
        h5["transforms/camera"] = camera
        h5["camera/intrinsic"] = np.array(
            [[width * 0.7, 0, width / 2], [0, width * 0.7, height / 2], [0, 0, 1]], np.float32
        )
        for side, x in (("left", -0.1), ("right", 0.1)):
            cam_points = np.zeros((N, 21, 3))
            for k, joint in enumerate(EGODEX_HAND):
                p = np.array([x + 0.005 * k, 0.05 + 0.002 * k, 0.4]) + np.array([0.01, 0, 0]) * np.arange(N)[:, None]
                cam_points[:, k] = p
                pose = eye.copy()
                pose[:, :3, 3] = head + p
                h5[f"transforms/{side}{joint}"] = pose
                h5[f"confidences/{side}{joint}"] = np.full(N, 0.5 + 0.02 * k, np.float32)
            h5[f"transforms/{side}IndexFingerMetacarpal"] = eye
            h5[f"confidences/{side}IndexFingerMetacarpal"] = np.full(N, 0.01, np.float32)
            expected[side] = cam_points
        h5["transforms/hip"] = eye
        h5["confidences/hip"] = np.full(N, 0.3, np.float32)
        for key, value in attrs.items():
            h5.attrs[key] = value
    return expected["right"]


def _touch(root: Path, *relative: str) -> None:
    # Listing reads names only: empty files are enough.
    for rel in relative:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).touch()


def _cfg(adapter: str, root: Path, **extra) -> dict:
    return {"adapter": adapter, "path": str(root), "enabled": True, "speed_factor": 0.5, **extra}


# --- EgoDex: listing --------------------------------------------------------------------


def test_egodex_release_layout_lists_every_episode_with_the_part_in_its_id(tmp_path):
    root = tmp_path / "egodex"
    for part in ("part1", "part2"):  # the same <task>/<N> in two parts
        _touch(root, *[f"{part}/basic_pick_place/{i}.hdf5" for i in (10, 2, 0, 1)], f"{part}/basic_pick_place/0.mp4")
    _touch(root, "test/fold_towel/0.hdf5", "extra/empty_task/notes.txt")
    names = sources.list_episodes("egodex", _cfg("egodex", root))
    assert names == [
        *[f"part1--basic_pick_place--{i}" for i in (0, 1, 2, 10)],  # numeric order
        *[f"part2--basic_pick_place--{i}" for i in (0, 1, 2, 10)],
        "test--fold_towel--0",
    ]
    files = egodex.episode_files(_cfg("egodex", root))
    assert files["part2--basic_pick_place--0"] == [
        root / "part2/basic_pick_place/0.hdf5",
        root / "part2/basic_pick_place/0.mp4",
    ]
    assert files["part2--basic_pick_place--1"] == [root / "part2/basic_pick_place/1.hdf5"]


def test_egodex_flat_and_mixed_roots(tmp_path):
    flat = tmp_path / "flat"
    _touch(flat, "basic_pick_place/1.hdf5", "basic_pick_place/0.hdf5", "fold_towel/3.hdf5")
    assert sources.list_episodes("egodex", _cfg("egodex", flat)) == [
        "basic_pick_place--0",
        "basic_pick_place--1",
        "fold_towel--3",
    ]
    mixed = tmp_path / "mixed"
    _touch(mixed, "basic_pick_place/0.hdf5", "part1/basic_pick_place/0.hdf5")
    names = sources.list_episodes("egodex", _cfg("egodex", mixed))
    assert names == ["basic_pick_place--0", "part1--basic_pick_place--0"]


@pytest.mark.parametrize("adapter", ["egodex", "vitra"])
def test_a_root_with_no_episodes_fails_in_one_line_naming_the_path(tmp_path, adapter):
    root = tmp_path / "empty"
    _touch(root, "part1/basic_pick_place/readme.txt", "Annotation/statistics/x.json")
    with pytest.raises(EmptySourceError) as err:
        sources.list_episodes(adapter, _cfg(adapter, root))
    message = str(err.value)
    assert str(root) in message and "\n" not in message and "allow_empty" in message
    assert all(layout in message for layout in sources.adapter(adapter).LAYOUTS)
    assert sources.list_episodes(adapter, _cfg(adapter, root, allow_empty=True)) == []


# --- EgoDex: the instruction rule --------------------------------------------------------


@pytest.mark.parametrize(
    "attrs, expected",
    [
        ({"llm_type": "reversible", "which_llm_description": "1"}, "first"),
        ({"llm_type": "reversible", "which_llm_description": "2"}, "second"),
        ({"llm_type": "reversible"}, "first"),  # absent = '1'
        ({"llm_type": np.bytes_(b"reversible"), "which_llm_description": np.bytes_(b"2")}, "second"),
        ({"llm_type": "reversible", "which_llm_description": "2", "llm_description2": "None"}, "first"),
        ({"llm_type": "reversible", "which_llm_description": "2", "llm_description2": ""}, "first"),
        ({"llm_type": "reset", "which_llm_description": "2"}, "first"),
        ({}, "first"),
    ],
)
def test_egodex_instruction_follows_apples_rule(tmp_path, attrs, expected):
    path = tmp_path / "a.hdf5"
    with h5py.File(path, "w") as h5:
        h5.attrs["llm_description"] = np.bytes_(b"first") if "llm_type" in attrs else "first"
        h5.attrs["llm_description2"] = "second"
        for key, value in attrs.items():
            h5.attrs[key] = value
    with h5py.File(path, "r") as h5:
        assert egodex.instruction(h5.attrs) == expected


# --- EgoDex: ingest of an mp4v episode in the release layout, at a working size ----------


def test_egodex_ingests_an_mp4v_release_episode_at_the_working_size(tmp_path):
    root = tmp_path / "egodex"
    folder = root / "part3" / "basic_pick_place"
    attrs = {
        "llm_type": "reversible",
        "which_llm_description": "2",
        "llm_description": "pick up the cup",
        "llm_description2": "put the cup down",
        "task": "basic_pick_place",
        "environment": "kitchen",
    }
    right = _egodex_file(folder / "0.hdf5", attrs)
    _video(folder / "0.mp4", 64, 36, codec="mpeg4")
    with av.open(str(folder / "0.mp4")) as container:
        assert container.streams.video[0].codec_context.name == "mpeg4"  # MPEG-4 Part 2, as released
    _touch(root, "part1/basic_pick_place/0.hdf5")  # the same <task>/<N> in another part
    cfg = _cfg("egodex", root, max_side_px=32)
    assert sources.list_episodes("egodex", cfg) == ["part1--basic_pick_place--0", "part3--basic_pick_place--0"]
    out = tmp_path / "out"
    egodex.ingest(cfg, "egodex", "part3--basic_pick_place--0", out)

    meta = episode_io.read_meta(out)
    assert (meta.width, meta.height, meta.num_frames) == (32, 18, N)
    # K of the half-size image: f' = f/2, c' = (c + 1/2)/2 − 1/2 (pixel centres at integers)
    np.testing.assert_allclose(meta.intrinsics, [[22.4, 0, 15.75], [0, 22.4, 8.75], [0, 0, 1]], rtol=1e-5)
    assert meta.provenance["source_size"] == [64, 36]
    assert meta.instruction == "put the cup down"
    assert meta.provenance["part"] == "part3" and meta.provenance["task"] == "basic_pick_place"
    assert meta.provenance["camera_convention"] == "opencv"
    assert read_frames(out / "rgb.mp4").shape == (N, 18, 32, 3)
    hands = tables.read_table(out / "hands.parquet", tables.HANDS_SCHEMA)
    arrays = tables.hand_arrays(hands, "right", N)
    np.testing.assert_allclose(arrays["keypoints"], right, atol=1e-5)
    np.testing.assert_allclose(arrays["keypoint_confidence"][0], 0.5 + 0.02 * np.arange(21), rtol=1e-6)


def test_egodex_flat_ids_are_unchanged(tmp_path):
    root = tmp_path / "egodex"
    _touch(root, "basic pick place/0.hdf5")
    (name,) = sources.list_episodes("egodex", _cfg("egodex", root))
    assert name.startswith("basic_pick_place--0-")  # a short hash: the name had a space


# --- VITRA-1M ------------------------------------------------------------------------------

UUID = "0a02a1ed-a327-4753-b270-e95298984b96"


def _vitra_npy(path: Path, video_name: str, *, capture=(128, 96), lead: int = 2) -> Path:
    """One VITRA episode dict as data/data.md documents it, saved the way the release is
    (``np.save`` of a dict: a pickled 0-d object array)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    W, H = capture
    joints = np.zeros((N, 21, 3), np.float32)
    joints[..., 2] = 0.4
    joints[..., 0] = np.linspace(-0.05, 0.05, 21)
    hand = {
        "beta": np.zeros(10, np.float32),
        "global_orient_camspace": np.tile(np.eye(3, dtype=np.float32), (N, 1, 1)),
        "transl_camspace": joints[:, 0],
        "kept_frames": [1] * N,
        "joints_camspace": joints,
        "joints_worldspace": joints,
    }
    info = {
        "video_clip_id_segment": [],
        "extrinsics": np.tile(np.eye(4, dtype=np.float32), (N, 1, 1)),
        "intrinsics": np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]], np.float32),
        "video_decode_frame": list(range(lead, lead + N)),
        "video_name": video_name,
        "avg_speed": 0.01,
        "total_rotvec_degree": 1.0,
        "total_transl_dist": 0.1,
        "anno_type": "left",
        "text": {"left": [("Open the drawer.", (0, N))], "right": []},
        "text_rephrase": {"left": [(["Pull the drawer open."], (0, N))], "right": []},
        "left": hand,
        "right": {**hand, "kept_frames": [0] * N},
    }
    np.save(path, info, allow_pickle=True)
    return path


@pytest.fixture
def vitra_1m(tmp_path) -> Path:
    """Two datasets (Ego4D, EPIC) and the same Ego4D file name in two Ego4D folders."""
    root = tmp_path / "vitra"
    for dataset in ("ego4d_cooking_and_cleaning", "ego4d_other"):
        _vitra_npy(root / f"Annotation/{dataset}/episodic_annotations/Ego4D_{UUID}_ep_000003.npy", UUID)
        np.savez(root / f"Annotation/{dataset}/episode_frame_index.npz", index_frame_pair=np.zeros((1, 2), np.int64))
    _vitra_npy(root / "Annotation/epic/episodic_annotations/epic_P01_01_ep_000000.npy", "P01_01")
    (root / "Annotation/statistics").mkdir()
    _video(root / "Video/Epic-Kitchen_root/P01_01.MP4", 64, 48, codec="h264", n=N + 2)
    return root


def test_vitra_1m_lists_every_dataset_with_distinct_ids(vitra_1m):
    names = sources.list_episodes("vitra", _cfg("vitra", vitra_1m))
    assert names == [
        f"ego4d_cooking_and_cleaning--Ego4D_{UUID}_ep_000003",
        f"ego4d_other--Ego4D_{UUID}_ep_000003",
        "epic--epic_P01_01_ep_000000",
    ]


def test_vitra_1m_epic_video_from_the_default_folder(vitra_1m, tmp_path):
    cfg = _cfg("vitra", vitra_1m, max_side_px=32)
    out = tmp_path / "out"
    vitra.ingest(cfg, "vitra", "epic--epic_P01_01_ep_000000", out)
    meta = episode_io.read_meta(out)
    # K at the 128×96 capture → the 64×48 video by VITRA's (W/2cx, H/2cy) → f 50, c (32, 24);
    # → the 32×24 working size: f' = f/2, c' = (c + 1/2)/2 − 1/2
    assert (meta.width, meta.height, meta.num_frames) == (32, 24, N)
    np.testing.assert_allclose(meta.intrinsics, [[25, 0, 15.75], [0, 25, 11.75], [0, 0, 1]])
    assert meta.instruction == "Open the drawer." and meta.hands == ["left"]
    assert meta.provenance["frame_range"] == [2, 2 + N] and meta.provenance["dataset"] == "epic"
    assert not meta.provenance["undistorted"]


def test_vitra_1m_ego4d_needs_undistorted_videos(vitra_1m, tmp_path):
    name = f"ego4d_other--Ego4D_{UUID}_ep_000003"
    annotation = vitra_1m / f"Annotation/ego4d_other/episodic_annotations/Ego4D_{UUID}_ep_000003.npy"
    with pytest.raises(InputError) as err:
        vitra.ingest(_cfg("vitra", vitra_1m), "vitra", name, tmp_path / "out")
    assert str(annotation) in str(err.value) and "undistorted_videos.ego4d" in str(err.value)
    assert "\n" not in str(err.value)

    cfg = _cfg("vitra", vitra_1m, undistorted_videos={"ego4d": str(tmp_path / "undistorted")})
    with pytest.raises(InputError, match="undistorted video .* not found"):
        vitra.ingest(cfg, "vitra", name, tmp_path / "out")
    with pytest.raises(ConfigError, match="undistorted_videos.ego4d"):
        vitra.ingest(_cfg("vitra", vitra_1m, videos={"ego4d": "Video/Ego4D_root"}), "vitra", name, tmp_path / "out")

    _video(tmp_path / "undistorted" / f"{UUID}.mp4", 64, 48, codec="mpeg4", n=N + 2)
    vitra.ingest(cfg, "vitra", name, tmp_path / "out")
    meta = episode_io.read_meta(tmp_path / "out")
    assert meta.provenance["undistorted"] and meta.provenance["video"] == str(tmp_path / "undistorted" / f"{UUID}.mp4")
    assert (meta.width, meta.height, meta.num_frames) == (64, 48, N)


def test_vitra_flat_layout_still_listed_beside_vitra_1m(vitra_1m):
    _touch(vitra_1m, "annotations/Ego4D_abc_ep_000001.npy")
    names = sources.list_episodes("vitra", _cfg("vitra", vitra_1m))
    assert names[0] == "Ego4D_abc_ep_000001" and len(names) == 4 and len(set(names)) == 4
