"""The episode folder contract: atomic writes, frame-exact video, tables, safe .npz reads."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot.errors import InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.atomic import atomic_dir, atomic_file
from ego2robot.io.video import read_frames, video_info, write_video
from ego2robot.sources import synthetic
from tests.conftest import GT_CONFIG


def test_atomic_file_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), atomic_file(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_replaces_whole_or_not_at_all(tmp_path):
    target = tmp_path / "episode"
    with atomic_dir(target) as tmp:
        (tmp / "a").write_text("1")
    with pytest.raises(RuntimeError), atomic_dir(target) as tmp:
        (tmp / "a").write_text("2")
        raise RuntimeError("killed")
    assert (target / "a").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode"]


def test_video_round_trip_is_frame_exact(tmp_path):
    rng = np.random.default_rng(0)
    # Smooth frames with a frame counter bar so every decoded frame is identifiable.
    frames = np.zeros((23, 48, 64, 3), np.uint8)
    for t in range(len(frames)):
        frames[t, :, : 2 * t + 2] = 200
        frames[t, 30:, :, 1] = rng.integers(0, 255)
    path = tmp_path / "v.mp4"
    assert write_video(path, iter(frames), fps=29.97) == 23
    info = video_info(path)
    assert (info.width, info.height, info.num_frames) == (64, 48, 23)
    assert abs(info.fps - 29.97) < 1e-3
    decoded = read_frames(path)
    assert decoded.shape == frames.shape
    assert np.abs(decoded.astype(int) - frames.astype(int)).mean() < 3


def test_corrupt_video_is_a_one_line_input_error(tmp_path):
    path = tmp_path / "bad.mp4"
    path.write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"garbage" * 100)
    with pytest.raises(InputError) as err:
        read_frames(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_npz_reader_refuses_pickles(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, payload=np.array([{"a": 1}], dtype=object))
    with pytest.raises(InputError, match="pickled"):
        episode_io.read_npz(path)


def test_npz_reader_refuses_arrays_a_tiny_file_claims_are_huge(tmp_path):
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**11,)})
    path = tmp_path / "claims.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("depth.npy", header.getvalue())  # 800 GB declared, no data
    assert path.stat().st_size < 1000
    with pytest.raises(InputError, match=r"claims\.npz: 'depth\.npy' of shape \(100000000000,\) takes the arrays past"):
        episode_io.read_npz(path)
    with pytest.raises(InputError, match="not a readable .npz"):
        (tmp_path / "junk.npz").write_bytes(b"PK not a zip")
        episode_io.read_npz(tmp_path / "junk.npz")


def test_hands_table_round_trip():
    kp = {"right": np.random.default_rng(1).normal(size=(5, 21, 3))}
    valid = {"right": np.array([1, 1, 0, 1, 1], bool)}
    table = tables.hands_table(kp, valid)
    arrays = tables.hand_arrays(table, "right", 5)
    np.testing.assert_array_equal(arrays["keypoints"], kp["right"])
    np.testing.assert_array_equal(arrays["valid"], valid["right"])
    assert np.isnan(tables.hand_arrays(table, "left", 5)["keypoints"]).all()


def test_table_with_wrong_column_type_names_the_column(tmp_path):
    import pyarrow as pa

    path = tmp_path / "camera.parquet"
    tables.write_table(path, pa.table({"frame": pa.array([0], pa.int32()), "timestamp": [0.0], "T_world_cam": ["x"]}))
    with pytest.raises(InputError, match="T_world_cam"):
        tables.read_table(path, tables.CAMERA_SCHEMA)


def test_synthetic_episode_folder_round_trip(tmp_path):
    cfg = {**GT_CONFIG, "duration_s": 0.6}
    ep = synthetic.generate(cfg, "synthetic", "bimanual-000")
    out = tmp_path / "bimanual-000"
    synthetic.write_episode(ep, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bimanual-000"]
    for name in episode_io.EPISODE_FILES:
        assert (out / name).is_file()
    meta = episode_io.read_meta(out)
    assert meta == ep.meta
    decoded = read_frames(out / "rgb.mp4")
    assert decoded.shape == ep.rendered.rgb.shape
    assert np.abs(decoded.astype(float) - ep.rendered.rgb).mean() < 4  # H.264 at crf 17
    poses = tables.camera_poses(tables.read_table(out / "camera.parquet", tables.CAMERA_SCHEMA))
    np.testing.assert_allclose(poses, ep.animation.T_world_cam)
    hands = tables.read_table(out / "hands.parquet", tables.HANDS_SCHEMA)
    for side in ("left", "right"):
        np.testing.assert_allclose(
            tables.hand_arrays(hands, side, meta.num_frames)["keypoints"], ep.keypoints_cam[side]
        )
    gt = synthetic.read_ground_truth(out)
    np.testing.assert_array_equal(gt["arm_mask"], ep.rendered.arm_mask)
    np.testing.assert_array_equal(gt["clean_plate"], ep.rendered.clean_plate)
    np.testing.assert_allclose(gt["depth"], ep.rendered.depth, atol=1e-4)
    np.testing.assert_allclose(gt["depth_clean"], ep.rendered.depth_clean, atol=1e-4)


def test_meta_with_bad_intrinsics_is_rejected(tmp_path):
    meta = episode_io.EpisodeMeta("s", "e", 30.0, 64, 48, 3, "x", ["right"], [[0, 0, 1], [0, 1, 1], [0, 0, 1]])
    episode_io.write_meta(tmp_path, meta)
    with pytest.raises(InputError, match="intrinsics"):
        episode_io.read_meta(tmp_path)


def test_no_plain_pickle_in_package():
    """Dataset files are never unpickled with the plain loader."""
    from pathlib import Path

    for path in Path(episode_io.__file__).resolve().parents[1].rglob("*.py"):
        text = path.read_text()
        assert "pickle.load(" not in text and "allow_pickle=True" not in text, path


def test_tables_are_built_and_read_without_importing_pandas():
    """pa.array / to_numpy import pandas through pyarrow's shim (~1 s in every job); the
    table helpers build from and read to buffers instead, with the same values."""
    import subprocess
    import sys

    code = """
import sys, tempfile
import numpy as np, pyarrow as pa
from pathlib import Path
from ego2robot.io import tables
rng = np.random.default_rng(0)
kp = {"left": rng.normal(size=(7, 21, 3)), "right": rng.normal(size=(7, 21, 3))}
valid = {"left": rng.uniform(size=7) < 0.5, "right": np.ones(7, bool)}
path = Path(tempfile.mkdtemp()) / "hands.parquet"
tables.write_table(path, tables.hands_table(kp, valid))
arrays = tables.hand_arrays(tables.read_table(path, tables.HANDS_SCHEMA), "left", 7)
assert np.array_equal(arrays["keypoints"][arrays["valid"]], kp["left"][valid["left"]])
assert np.array_equal(arrays["valid"], valid["left"])
poses = np.tile(np.eye(4), (5, 1, 1)) + rng.normal(size=(5, 4, 4))
tables.write_table(path.with_name("camera.parquet"), tables.camera_table(poses, 10.0))
read = tables.read_table(path.with_name("camera.parquet"), tables.CAMERA_SCHEMA)
assert np.array_equal(tables.camera_poses(read), poses)
# sliced arrays keep their offset (bits and values)
flags = tables.arrow_array(np.array([1, 0, 1, 1, 0, 0, 1, 0, 1], bool), pa.bool_()).slice(3, 5)
assert tables.numpy_of(flags).tolist() == [True, False, False, True, False]
values = tables.arrow_array(np.arange(9.0), pa.float64()).slice(2, 3)
assert tables.numpy_of(values).tolist() == [2.0, 3.0, 4.0]
assert tables.arrow_array(["a", "bé", ""], pa.string()).to_pylist() == ["a", "bé", ""]
print("pandas" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
