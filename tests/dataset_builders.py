"""Small files in each real dataset schema, built from a synthetic episode (real pixels,
known ground truth), for the adapter tests."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import zarr
from scipy.spatial.transform import Rotation

from ego2robot.io.video import write_video
from ego2robot.sim.motion import SHOULDER
from ego2robot.sources import egodex, synthetic

OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])
SMALL = {"seed": 3, "episodes": {}, "width": 160, "height": 120, "fps": 15, "fovy_deg": 70, "duration_s": 1.0}


def small_episode(kind: str = "bimanual-000") -> synthetic.SyntheticEpisode:
    return synthetic.generate(SMALL, "synthetic", kind)


def _world_keypoints(ep, side):
    return ep.animation.keypoints_world(side)


def build_egodex(
    root: Path,
    ep,
    task: str = "basic pick place",
    index: int = 0,
    *,
    drop: str | None = None,
    bad_shape: str | None = None,
) -> Path:
    folder = root / task
    folder.mkdir(parents=True, exist_ok=True)
    n = ep.meta.num_frames
    write_video(folder / f"{index}.mp4", iter(ep.rendered.rgb), ep.meta.fps)
    path = folder / f"{index}.hdf5"
    with h5py.File(path, "w") as h5:
        h5["transforms/camera"] = ep.animation.T_world_cam @ OPENGL  # ARKit camera axes
        h5["camera/intrinsic"] = np.asarray(ep.meta.K)
        for side in ep.meta.hands:
            world = _world_keypoints(ep, side)
            for k, joint in enumerate(egodex.JOINTS):
                T = np.tile(np.eye(4), (n, 1, 1))
                T[:, :3, 3] = world[:, k]
                h5[f"transforms/{side}{joint}"] = T
                h5[f"confidences/{side}{joint}"] = np.full(n, 0.9)
            # The arm as EgoDex records it: shoulder, upper arm (at the shoulder joint), forearm (at the elbow).
            for joint, position in (
                ("Shoulder", SHOULDER[side]),
                ("Arm", SHOULDER[side]),
                ("Forearm", ep.animation.elbow[side]),
            ):
                T = np.tile(np.eye(4), (n, 1, 1))
                T[:, :3, 3] = position
                h5[f"transforms/{side}{joint}"] = T
        h5.attrs["llm_description"] = "the first description"
        h5.attrs["llm_description2"] = "the reversed description"
        h5.attrs["llm_type"] = "reversible"
        h5.attrs["which_llm_description"] = 2
        if drop:
            del h5[drop]
        if bad_shape:
            del h5[bad_shape]
            h5[bad_shape] = np.zeros((n, 3))
    return path


def build_vitra(root: Path, ep, name: str = "Ego4D_abc-123_ep_000007", lead_frames: int = 2) -> Path:
    (root / "annotations").mkdir(parents=True, exist_ok=True)
    (root / "videos").mkdir(parents=True, exist_ok=True)
    n = ep.meta.num_frames
    # The raw video has extra frames before the episode; the episode decodes frames lead..lead+n-1.
    raw = np.concatenate([np.repeat(ep.rendered.rgb[:1] // 2, lead_frames, axis=0), ep.rendered.rgb])
    write_video(root / "videos" / "abc-123.mp4", iter(raw), ep.meta.fps)
    K = np.asarray(ep.meta.K)
    W, H = ep.meta.width, ep.meta.height
    K_capture = np.diag([2.0, 2.0, 1.0]) @ K  # at twice the shipped resolution,
    K_capture[0, 2], K_capture[1, 2] = W, H  # principal point at the capture image's centre
    info = {
        "video_clip_id_segment": [],
        "extrinsics": np.linalg.inv(ep.animation.T_world_cam),
        "intrinsics": K_capture,
        "video_decode_frame": list(range(lead_frames, lead_frames + n)),
        "video_name": "abc-123",
        "avg_speed": 0.01,
        "anno_type": "right",
        "text": {"right": [("pick up the cube", (0, n - 1))], "left": [("hold the plate", (0, n - 1))]},
        "text_rephrase": {"right": [(["grab the cube"], (0, n - 1))], "left": []},
    }
    for side in ("left", "right"):
        kp = ep.keypoints_cam.get(side)
        info[side] = {
            "beta": np.zeros(10),
            "joints_camspace": kp if kp is not None else np.zeros((n, 21, 3)),
            "joints_worldspace": _world_keypoints(ep, side) if kp is not None else np.zeros((n, 21, 3)),
            "kept_frames": [1] * n if kp is not None else [0] * n,
        }
    path = root / "annotations" / f"{name}.npy"
    np.save(path, np.array(info, dtype=object), allow_pickle=True)
    return path


def build_egoverse_zarr(root: Path, ep, name: str = "episode_0001", pad: int = 3) -> Path:
    """An EgoVerse Zarr v3 store (the real layout, docs/sources.md) from a synthetic
    episode: JPEG frames, wxyz camera-to-world head poses, world keypoints in MANO order,
    ``[K|0]`` intrinsics, every array padded by ``pad`` rows, no annotations (one episode
    named ``name``, instruction from ``task_description``)."""
    import cv2
    from zarr.core.dtype import VariableLengthBytes

    n = ep.meta.num_frames
    group = zarr.open_group(str(root / f"{name}.zarr"), mode="w", zarr_format=3)
    padded = lambda a: np.concatenate([a, np.zeros((pad, *a.shape[1:]), a.dtype)])  # noqa: E731
    jpegs = np.empty(n + pad, dtype=object)
    for t in range(n + pad):
        jpegs[t] = cv2.imencode(".jpg", cv2.cvtColor(ep.rendered.rgb[min(t, n - 1)], cv2.COLOR_RGB2BGR))[1].tobytes()
    group.create_array("images.front_1", shape=(n + pad,), chunks=(1,), dtype=VariableLengthBytes())[:] = jpegs
    for side in ep.meta.hands:
        group.create_array(f"{side}.obs_keypoints", data=padded(_world_keypoints(ep, side).reshape(n, 63)))
    T = ep.animation.T_world_cam
    xyzw = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    group.create_array("obs_head_pose", data=padded(np.concatenate([T[:, :3, 3], xyzw[:, [3, 0, 1, 2]]], axis=1)))
    group.create_array(
        "obs_rgb_timestamps_ns",
        data=padded(1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * round(1e9 / ep.meta.fps)),
    )
    K = np.hstack([np.asarray(ep.meta.K), np.zeros((3, 1))])
    group.attrs.update(
        {
            "embodiment": "human_bimanual",
            "schema_version": "v3.1",
            "total_frames": n,
            "fps": int(ep.meta.fps),
            "task_name": "pick_place",
            "task_description": "pick up the cube",
            "intrinsics": {"front_1": K.tolist()},
        }
    )
    return root / f"{name}.zarr"


def build_folder_episode(
    root: Path,
    name: str,
    ep,
    *,
    frames: int | None = None,
    K=None,
    keypoints_shift=None,
    bad_keypoints: float | None = None,
    valid: bool = True,
    meta_frames: int | None = None,
    truncate_video: bool = False,
) -> Path:
    """One episode folder of the folder adapter (the episode contract) from a synthetic
    episode, optionally damaged: cut to ``frames`` frames, other intrinsics ``K``, keypoints
    shifted by ``keypoints_shift`` (m, camera frame) or set to ``bad_keypoints`` (NaN/inf)
    on frames 3–5, no valid hand row, ``num_frames`` in episode.json = ``meta_frames``, or the
    video cut in half."""
    from dataclasses import replace

    from ego2robot.io import episode as episode_io
    from ego2robot.io import tables

    n = ep.meta.num_frames if frames is None else frames
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    write_video(folder / "rgb.mp4", iter(ep.rendered.rgb[:n]), ep.meta.fps)
    if truncate_video:
        data = (folder / "rgb.mp4").read_bytes()
        (folder / "rgb.mp4").write_bytes(data[: len(data) // 2])
    tables.write_table(folder / "camera.parquet", tables.camera_table(ep.animation.T_world_cam[:n], ep.meta.fps))
    keypoints = {side: kp[:n].copy() for side, kp in ep.keypoints_cam.items()}
    for kp in keypoints.values():
        if keypoints_shift is not None:
            kp += np.asarray(keypoints_shift)
        if bad_keypoints is not None:
            kp[3:6] = bad_keypoints
    tables.write_table(
        folder / "hands.parquet", tables.hands_table(keypoints, {side: np.full(n, valid) for side in keypoints})
    )
    meta = replace(
        ep.meta,
        episode=name,
        num_frames=n if meta_frames is None else meta_frames,
        K=np.asarray(ep.meta.K if K is None else K).tolist(),
        has_ground_truth=False,
    )
    (folder / "episode.json").write_text(json.dumps(episode_io.asdict(meta), indent=2))
    return folder
