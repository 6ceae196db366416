"""Path A adapters: each real schema → the standard episode folder, and bad files → one line."""

from __future__ import annotations

import os
import re
import shutil

import numpy as np
import pytest

from ego2robot.errors import InputError
from ego2robot.geometry.camera import project
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.video import read_frames
from ego2robot.sources import adapter, synthetic, vitra
from tests import dataset_builders as build


@pytest.fixture(scope="module")
def episode():
    return build.small_episode("bimanual-000")


def _read(out):
    meta = episode_io.read_meta(out)
    camera = tables.camera_poses(tables.read_table(out / "camera.parquet", tables.CAMERA_SCHEMA))
    hands = tables.read_table(out / "hands.parquet", tables.HANDS_SCHEMA)
    kp = {side: tables.hand_arrays(hands, side, meta.num_frames) for side in meta.hands}
    return meta, camera, kp


def _assert_matches_ground_truth(out, ep, atol=1e-6):
    meta, camera, kp = _read(out)
    assert meta.num_frames == ep.meta.num_frames and meta.hands == ep.meta.hands
    np.testing.assert_allclose(camera, ep.animation.T_world_cam, atol=atol)
    for side in meta.hands:
        assert kp[side]["valid"].all()
        np.testing.assert_allclose(kp[side]["keypoints"], ep.keypoints_cam[side], atol=atol)
    assert read_frames(out / "rgb.mp4").shape == ep.rendered.rgb.shape
    return meta


def _ingest(name, cfg, tmp_path):
    module = adapter(cfg["adapter"])
    episodes = module.list_episodes(cfg)
    assert len(episodes) == 1, episodes
    out = tmp_path / "out" / episodes[0]
    module.ingest(cfg, "src", episodes[0], out)
    return episodes[0], out


def test_egodex(episode, tmp_path):
    build.build_egodex(tmp_path / "egodex", episode)
    cfg = {"adapter": "egodex", "path": str(tmp_path / "egodex"), "enabled": True, "speed_factor": 0.6}
    name, out = _ingest("egodex", cfg, tmp_path)
    assert name.startswith("basic_pick_place--0")
    meta = _assert_matches_ground_truth(out, episode)
    assert meta.instruction == "the reversed description"  # reversible + which_llm_description 2
    assert meta.provenance["camera_convention"] == "opengl"
    # the arm chain, in the camera frame, ends at the hand's wrist keypoint
    arms = episode_io.read_arm_joints(out, meta.num_frames)
    hands = tables.read_table(out / "hands.parquet", tables.HANDS_SCHEMA)
    for side in meta.hands:
        assert arms[side].shape == (meta.num_frames, 4, 3)
        wrist = tables.hand_arrays(hands, side, meta.num_frames)["keypoints"][:, 0]
        np.testing.assert_allclose(arms[side][:, -1], wrist, atol=1e-5)


@pytest.mark.parametrize(
    "drop, bad_shape, message",
    [
        ("transforms/camera", None, "missing key 'transforms/camera'"),
        ("camera/intrinsic", None, "missing key 'camera/intrinsic'"),
        (None, "transforms/rightThumbTip", "'transforms/rightThumbTip' has shape"),
    ],
)
def test_egodex_bad_file_is_one_line_naming_file_and_key(episode, tmp_path, drop, bad_shape, message):
    path = build.build_egodex(tmp_path / "egodex", episode, drop=drop, bad_shape=bad_shape)
    cfg = {"adapter": "egodex", "path": str(tmp_path / "egodex"), "enabled": True, "speed_factor": 0.6}
    module = adapter("egodex")
    with pytest.raises(InputError) as err:
        module.ingest(cfg, "src", module.list_episodes(cfg)[0], tmp_path / "out")
    assert str(path) in str(err.value) and message in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()


def test_vitra_rescales_intrinsics_and_cuts_frames(episode, tmp_path):
    build.build_vitra(tmp_path / "vitra", episode, lead_frames=2)
    cfg = {"adapter": "vitra", "path": str(tmp_path / "vitra"), "enabled": True, "speed_factor": 0.25}
    _, out = _ingest("vitra", cfg, tmp_path)
    meta = _assert_matches_ground_truth(out, episode)
    assert meta.instruction == "pick up the cube"
    # projected keypoints land on the hand with the rescaled intrinsics
    hits = total = 0
    for side in meta.hands:
        uv = np.round(project(episode.keypoints_cam[side], meta.intrinsics)).astype(int)
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < meta.width) & (uv[..., 1] >= 0) & (uv[..., 1] < meta.height)
        t, k = np.nonzero(inside)
        hits += episode.rendered.arm_mask[t, uv[t, k, 1], uv[t, k, 0]].sum()
        total += len(t)
    assert hits / total > 0.95
    # the episode's frames are the annotated ones, not the raw video's lead-in
    frames = read_frames(out / "rgb.mp4").astype(float)
    assert np.abs(frames - episode.rendered.rgb).mean() < 6


def test_vitra_rescale_formula():
    K = np.array([[1000.0, 0, 960], [0, 1000.0, 540], [0, 0, 1]])
    np.testing.assert_allclose(vitra.rescale_intrinsics(K, 480, 270), [[250, 0, 240], [0, 250, 135], [0, 0, 1]])


def test_vitra_refuses_pickled_code_and_runs_nothing(episode, tmp_path):
    root = tmp_path / "vitra"
    build.build_vitra(root, episode)
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    evil = root / "annotations" / "Ego4D_abc-123_ep_000007.npy"
    np.save(evil, np.array({"extrinsics": Payload()}, dtype=object), allow_pickle=True)
    cfg = {"adapter": "vitra", "path": str(root), "enabled": True, "speed_factor": 0.25}
    with pytest.raises(InputError, match="refused to unpickle"):
        adapter("vitra").ingest(cfg, "src", adapter("vitra").list_episodes(cfg)[0], tmp_path / "out")
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_egoverse_zarr(episode, tmp_path):
    # The real store layout from the synthetic episode; tests/test_sources_egoverse.py has the rest.
    build.build_egoverse_zarr(tmp_path / "egoverse", episode, pad=3)
    cfg = {"adapter": "egoverse", "path": str(tmp_path / "egoverse"), "enabled": True, "speed_factor": 0.45}
    _, out = _ingest("egoverse", cfg, tmp_path)
    meta = _assert_matches_ground_truth(out, episode)  # zero padding dropped: T frames, not T + 3
    assert meta.fps == pytest.approx(15.0) and meta.instruction == "pick up the cube"
    assert meta.provenance["intrinsics_from"] == "attrs.intrinsics.front_1"


def test_egoverse_missing_key(episode, tmp_path):
    store = build.build_egoverse_zarr(tmp_path / "egoverse", episode)
    shutil.rmtree(store / "obs_head_pose")
    cfg = {"adapter": "egoverse", "path": str(tmp_path / "egoverse"), "enabled": True, "speed_factor": 0.45}
    with pytest.raises(InputError, match="missing key 'obs_head_pose'"):
        adapter("egoverse").ingest(cfg, "src", "episode_0001", tmp_path / "out")


def test_folder(episode, tmp_path):
    synthetic.write_episode(episode, tmp_path / "mine" / "my take 1")
    cfg = {"adapter": "folder", "path": str(tmp_path / "mine"), "enabled": True, "speed_factor": 1.0}
    name, out = _ingest("folder", cfg, tmp_path)
    assert name.startswith("my_take_1")
    meta = _assert_matches_ground_truth(out, episode)
    assert meta.source == "src" and meta.episode == name


def test_folder_rejects_frame_count_mismatch(episode, tmp_path):
    folder = tmp_path / "mine" / "take"
    synthetic.write_episode(episode, folder)
    meta = episode_io.read_meta(folder)
    meta.num_frames += 1
    episode_io.write_meta(folder, meta)
    cfg = {"adapter": "folder", "path": str(tmp_path / "mine"), "enabled": True, "speed_factor": 1.0}
    with pytest.raises(InputError, match="rgb.mp4: has 15 frames, episode.json says 16"):
        adapter("folder").ingest(cfg, "src", "take", tmp_path / "out")


@pytest.mark.parametrize("name", ["../../etc/passwd", "..", "has space", "quote'\"", "$(touch pwned)", "a;b`c`", "-rf"])
def test_ids_from_file_names_are_safe_path_components(name):
    from ego2robot.sources.common import safe_id

    episode = safe_id("task", name)
    assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", episode), episode  # no "/", no leading "." or "-"
    assert safe_id("task", name) == episode  # stable
    assert safe_id("task", name + "x") != episode  # distinct names stay distinct


def test_an_episode_id_that_climbs_out_is_rejected_and_nothing_is_written(episode, tmp_path):
    root = tmp_path / "mine"
    synthetic.write_episode(episode, root / "take-01")
    cfg = {"adapter": "folder", "path": str(root), "enabled": True, "speed_factor": 1.0}
    for evil in ("../take-01", "../../x", "$(touch pwned)"):
        with pytest.raises(InputError, match="episode folder not found"):
            adapter("folder").ingest(cfg, "mine", evil, tmp_path / "out" / "x")
    assert not (tmp_path / "out").exists() and not list(tmp_path.rglob("pwned"))


def test_a_target_with_shell_syntax_matches_no_rule_and_runs_nothing(tmp_path):
    from tests.helpers import copy_repo, snakemake

    repo = copy_repo(tmp_path / "repo")
    for target in (
        "data/action/synthetic/$(touch pwned)/gripper.parquet",
        "data/action/synthetic/../../x/gripper.parquet",
    ):
        result = snakemake(repo, "-n", "--cores", "1", target, check=False)
        assert result.returncode != 0 and "MissingRuleException" in result.stdout + result.stderr
    assert not list(tmp_path.rglob("pwned"))


@pytest.mark.parametrize("adapter_name", ["folder", "video"])
def test_an_empty_folder_or_video_source_is_one_line_naming_source_path_and_layout(tmp_path, adapter_name):
    from ego2robot import sources
    from ego2robot.errors import EmptySourceError

    (tmp_path / "notes.txt").write_text("not an episode")
    cfg = {"adapter": adapter_name, "path": str(tmp_path), "enabled": True, "speed_factor": 1.0}
    listing = sources.list_videos if adapter_name == "video" else sources.list_episodes
    with pytest.raises(EmptySourceError) as err:
        listing("mine", cfg)
    message = str(err.value)
    assert "\n" not in message and str(tmp_path) in message and "'mine'" in message
    assert ("*.mp4" if adapter_name == "video" else "episode.json") in message
    assert listing("mine", {**cfg, "allow_empty": True}) == []
