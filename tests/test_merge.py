"""Merging LeRobot v3.0 datasets (ego2robot/export/lerobot/merge.py, docs/merge.md).

First on small datasets written with the project's own writer (no workflow, no lerobot):
indices contiguous, episodes and tasks remapped, statistics equal to a recomputation, video
files byte-copied, one-line refusals, repetition to a manifest's weights. Then with the real
lerobot 0.4.4 (``.venv-lerobot``): two demo exports of the shared finished run, merged with a
uniform manifest (so one is repeated 4 times, the other 3), are loaded frame for frame and
compared with the sources as lerobot loads them, and ``lerobot-train`` runs 3 steps of the
tiny ACT of tests/test_lerobot_train.py on the merge.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ego2robot import cli
from ego2robot.errors import InputError
from ego2robot.export import manifests
from ego2robot.export.lerobot.layout import ExportEpisode, FeatureSpec, VideoSettings
from ego2robot.export.lerobot.merge import merge_datasets, repetitions
from ego2robot.export.lerobot.stats import aggregate, vector_stats
from ego2robot.export.lerobot.writer import write_dataset
from tests.helpers import REPO, network_blocked_env
from tests.lerobot_load import command_env

VIDEO_KEY = "observation.images.ego"
VIDEO = VideoSettings("av1", "yuv420p", 30)
FILES = {"chunks_size": 1000, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200}


def _features(state_dim: int = 14) -> dict[str, FeatureSpec]:
    return {
        "observation.state": FeatureSpec("float32", (state_dim,)),
        "action": FeatureSpec("float32", (state_dim,)),
        "valid": FeatureSpec("bool", (2,), ["left", "right"]),
        "embodiment": FeatureSpec("string", (1,)),
    }


def make(
    root: Path,
    robot: str,
    lengths: tuple[int, ...],
    tasks: tuple[str, ...],
    *,
    fps: float = 10,
    width: int = 32,
    height: int = 24,
    state_dim: int = 14,
    base: float = 0.0,
) -> Path:
    """A small dataset of ``robot`` (embodiment ``h2r_<robot>``); frame g's state is base + g."""
    episodes, start = [], 0
    for e, (n, task) in enumerate(zip(lengths, tasks, strict=True)):
        g = np.arange(start, start + n)
        colours = [np.array([40 + (37 * k) % 170, 90, 200 - (53 * k) % 150], np.uint8) for k in g]

        def frames(colours=colours):
            return (c * np.ones((height, width, 1), np.uint8) for c in colours)

        data = {
            "observation.state": (base + g[:, None] + 0.01 * np.arange(state_dim)).astype(np.float32),
            "action": np.full((n, state_dim), e, np.float32),
            "valid": np.stack([g % 2 == 0, g % 3 == 0], axis=1),
            "embodiment": np.array([f"h2r_{robot}"] * n),
        }
        episodes.append(ExportEpisode(frames, data, task, {"source": "demo", "source_episode": f"{robot}-{e}"}))
        start += n
    extra = {"ego2robot": {"source": "demo", "morphology": robot, "embodiment": f"h2r_{robot}"}}
    write_dataset(
        root,
        episodes,
        fps=fps,
        video_key=VIDEO_KEY,
        features=_features(state_dim),
        width=width,
        height=height,
        video=VIDEO,
        robot_type=robot,
        extra_info=extra,
        **FILES,
    )
    return root


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict[str, Path]:
    """Two datasets of different robots sharing a task: a (2 episodes, 12 frames), b (3, 12)."""
    root = tmp_path_factory.mktemp("merge_inputs")
    return {
        "a": make(root / "a", "panda", (5, 7), ("pick", "place")),
        "b": make(root / "b", "ur5", (3, 4, 5), ("place", "push", "pick"), base=1000.0),
    }


def _table(folder: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(p) for p in sorted(folder.glob("chunk-*/file-*.parquet"))])


def _read(root: Path) -> tuple[dict, pa.Table, list[dict], list[str]]:
    """info.json, the data rows, the episodes rows and the tasks by task_index."""
    info = json.loads((root / "meta/info.json").read_text())
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pydict()
    by_index = [t for _, t in sorted(zip(tasks["task_index"], tasks["__index_level_0__"], strict=True))]
    return info, _table(root / "data"), _table(root / "meta/episodes").to_pylist(), by_index


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _video(root: Path, row: dict) -> Path:
    c, f = row[f"videos/{VIDEO_KEY}/chunk_index"], row[f"videos/{VIDEO_KEY}/file_index"]
    return root / f"videos/{VIDEO_KEY}/chunk-{c:03d}/file-{f:03d}.mp4"


def _check_against_sources(out: Path, sources: dict[str, Path]) -> tuple[dict, list[dict]]:
    """Every merged row and episode is its source's, with indices remapped and contiguous."""
    info, data, episodes, tasks = _read(out)
    src = {_read(p)[0]["ego2robot"]["morphology"]: (p, *_read(p)[1:]) for p in sources.values()}
    assert info["total_frames"] == data.num_rows == sum(e["length"] for e in episodes)
    assert info["total_episodes"] == len(episodes) and info["total_tasks"] == len(tasks) == len(set(tasks))
    assert info["splits"] == {"train": f"0:{len(episodes)}"}
    assert np.array_equal(np.asarray(data["index"]), np.arange(data.num_rows))
    assert [e["episode_index"] for e in episodes] == list(range(len(episodes)))
    rows = data.to_pylist()
    position = 0
    for ep in episodes:
        assert (ep["dataset_from_index"], ep["dataset_to_index"]) == (position, position + ep["length"])
        position += ep["length"]
        morphology = ep["source_dataset"].split("/")[1]
        root, src_data, src_episodes, src_tasks = src[morphology]
        src_ep = src_episodes[ep["source_dataset_episode_index"]]
        assert ep["tasks"] == src_ep["tasks"] and ep["source_episode"] == src_ep["source_episode"]
        assert ep["length"] == src_ep["length"]
        for bound in ("from_timestamp", "to_timestamp"):  # same range of a byte-identical file
            assert ep[f"videos/{VIDEO_KEY}/{bound}"] == src_ep[f"videos/{VIDEO_KEY}/{bound}"]
        assert _sha(_video(out, ep)) == _sha(_video(root, src_ep))
        for name in (c for c in ep if c.startswith(f"stats/{VIDEO_KEY}/")):
            assert ep[name] == src_ep[name]
        src_rows = src_data.slice(src_ep["dataset_from_index"], src_ep["length"]).to_pylist()
        for k, (row, src_row) in enumerate(zip(rows[ep["dataset_from_index"] : ep["dataset_to_index"]], src_rows)):
            assert row["episode_index"] == ep["episode_index"] and row["frame_index"] == k
            assert tasks[row["task_index"]] == src_tasks[src_row["task_index"]] == ep["tasks"][0]
            for key in ("observation.state", "action", "valid", "embodiment", "timestamp", "frame_index"):
                assert row[key] == src_row[key], (key, ep["episode_index"], k)
    return info, episodes


def _check_stats(out: Path) -> None:
    """meta/stats.json = lerobot's aggregation of per-episode stats recomputed from the data
    (the video's from the episodes table: the merge does not decode)."""
    info, data, episodes, _ = _read(out)
    stats = json.loads((out / "meta/stats.json").read_text())
    numeric = [k for k, ft in info["features"].items() if ft["dtype"] not in ("video", "string")]
    assert sorted(stats) == sorted([*numeric, VIDEO_KEY])
    for key in numeric:
        values = np.asarray(data[key].to_pylist(), dtype=np.float64).reshape(data.num_rows, -1)
        per_episode = [vector_stats(values[e["dataset_from_index"] : e["dataset_to_index"]]) for e in episodes]
        for ep, recomputed in zip(episodes, per_episode, strict=True):
            for name, value in recomputed.items():
                np.testing.assert_allclose(ep[f"stats/{key}/{name}"], value, rtol=1e-12, err_msg=f"{key}/{name}")
        for name, value in aggregate(per_episode).items():
            np.testing.assert_allclose(stats[key][name], value, rtol=1e-9, atol=1e-12, err_msg=f"{key}/{name}")
    video = [{n: np.asarray(e[f"stats/{VIDEO_KEY}/{n}"]) for n in stats[VIDEO_KEY]} for e in episodes]
    for name, value in aggregate(video).items():
        np.testing.assert_allclose(stats[VIDEO_KEY][name], value, rtol=1e-12)
    assert stats["index"]["count"] == [data.num_rows] and stats["index"]["max"] == [data.num_rows - 1]


def test_merge_remaps_indices_and_tasks_copies_videos_and_recomputes_stats(small, tmp_path):
    out = tmp_path / "merged"
    info = merge_datasets(out, [small["a"], small["b"]])
    checked, episodes = _check_against_sources(out, small)
    assert info == checked
    _check_stats(out)
    a_info = json.loads((small["a"] / "meta/info.json").read_text())
    assert info["features"] == a_info["features"] and info["fps"] == 10
    assert info["robot_type"] is None  # panda and ur5: lerobot's "no robot type"
    assert (info["total_episodes"], info["total_frames"]) == (5, 24)
    assert _read(out)[3] == ["pick", "place", "push"]  # united in order of first appearance
    assert [e["source_dataset"] for e in episodes] == ["demo/panda"] * 2 + ["demo/ur5"] * 3
    assert {e["repeat_index"] for e in episodes} == {0}
    videos = sorted((out / "videos" / VIDEO_KEY).rglob("*.mp4"))
    assert [p.relative_to(out / "videos" / VIDEO_KEY).as_posix() for p in videos] == [
        "chunk-000/file-000.mp4",
        "chunk-000/file-001.mp4",
    ]
    block = info["ego2robot"]
    assert block["merged"] and block["manifest"] is None and block["embodiments"] == ["h2r_panda", "h2r_ur5"]
    assert [(r["name"], r["repetition"], r["achieved_share"]) for r in block["inputs"]] == [
        ("demo/panda", 1, 0.5),
        ("demo/ur5", 1, 0.5),
    ]
    assert not list(tmp_path.glob(".merged.tmp-*"))


def test_the_same_robot_keeps_its_robot_type(small, tmp_path):
    other = make(tmp_path / "a2", "panda", (4,), ("pick",))
    info = json.loads((other / "meta/info.json").read_text())
    info["ego2robot"]["source"] = "other"  # a second source of the same morphology
    (other / "meta/info.json").write_text(json.dumps(info))
    merged = merge_datasets(tmp_path / "m", [small["a"], other])
    assert merged["robot_type"] == "panda" and merged["total_tasks"] == 2


def test_an_empty_export_adds_nothing(small, tmp_path):
    empty = make(tmp_path / "empty", "xarm", (), ())  # the skeleton of a morphology curation kept nothing of
    info = merge_datasets(tmp_path / "m", [empty, small["a"]])
    assert (info["total_episodes"], info["total_frames"], info["robot_type"]) == (2, 12, "panda")
    assert [r["merged_frames"] for r in info["ego2robot"]["inputs"]] == [0, 12]
    _check_against_sources(tmp_path / "m", {"a": small["a"]})
    with pytest.raises(InputError, match="no episode to merge"):
        merge_datasets(tmp_path / "m2", [empty])


def _manifest(path: Path, weights: dict[str, float]) -> Path:
    rows = [{"name": n, "group": "ego2robot", "location": f"/nowhere/{n}", "weight": w} for n, w in weights.items()]
    rows.append({"name": "droid", "group": "robot", "location": "/datasets/droid", "weight": 0.5})
    path.write_text(json.dumps({"name": "test", "ratio": {"ego2robot": 1, "robot": 1}, "datasets": rows}))
    return path


def test_repetition_matches_the_manifest_weights(small, tmp_path):
    # a: 12 frames, b: 12 frames; asked 3 : 1 of the Ego2R half -> a three times, b once
    manifest = _manifest(tmp_path / "mix.json", {"demo/panda": 0.375, "demo/ur5": 0.125})
    out = tmp_path / "merged"
    info = merge_datasets(out, [small["a"], small["b"]], manifest=manifest)
    _, episodes = _check_against_sources(out, small)
    _check_stats(out)
    rows = {r["name"]: r for r in info["ego2robot"]["inputs"]}
    assert (rows["demo/panda"]["repetition"], rows["demo/ur5"]["repetition"]) == (3, 1)
    assert rows["demo/panda"]["asked_share"] == pytest.approx(0.75) == rows["demo/panda"]["achieved_share"]
    assert info["total_frames"] == 48 and info["total_episodes"] == 9
    assert [(e["source_dataset_episode_index"], e["repeat_index"]) for e in episodes[:6]] == [
        (0, 0),
        (1, 0),
        (0, 1),
        (1, 1),
        (0, 2),
        (1, 2),
    ]
    assert len(list((out / "videos").rglob("*.mp4"))) == 2  # a repeat points at the same file range
    mix = info["ego2robot"]["manifest"]
    assert mix["not_merged"] == ["droid"] and mix["max_abs_share_error"] == pytest.approx(0.0, abs=1e-12)
    assert mix["weights_merged"] == pytest.approx(0.5)


def test_repetition_counts():
    assert repetitions([27, 36], [0.5, 0.5], 10) == [4, 3]  # 108 : 108
    assert repetitions([27, 36], [3 / 7, 4 / 7], 10) == [1, 1]  # weights by hours: nothing to repeat
    assert repetitions([100, 10], [0.5, 0.5], 4) == [1, 4]  # the cap: 100 : 40 is as close as it gets
    assert repetitions([10, 0, 10], [0.2, 0.5, 0.3], 10) == [2, 0, 3]  # an empty one takes nothing
    assert repetitions([10, 10], [0.0, 1.0], 10) == [0, 1]  # weight 0: left out
    shares = [0.1, 0.3, 0.6]
    r = repetitions([7, 11, 13], shares, 10)
    achieved = np.array(r) * [7, 11, 13] / np.dot(r, [7, 11, 13])
    assert np.abs(achieved - shares).sum() < 0.02, (r, achieved)


def _one_line_error(excinfo, path: Path, *words: str) -> str:
    message = str(excinfo.value)
    assert "\n" not in message and message.startswith(str(path)), message
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"fps": 15}, ("fps 15 differs from 10",)),
        ({"width": 48}, ("video info / frame size", VIDEO_KEY)),
        ({"state_dim": 7}, ("feature 'observation.state'", "shape [7]")),
    ],
    ids=["fps", "frame-size", "feature-shape"],
)
def test_incompatible_inputs_are_refused_in_one_line(small, tmp_path, change, words):
    odd = make(tmp_path / "odd", "ur5", (3,), ("pick",), **change)
    with pytest.raises(InputError) as excinfo:
        merge_datasets(tmp_path / "m", [small["a"], odd])
    print(_one_line_error(excinfo, odd / "meta/info.json", *words))
    assert not (tmp_path / "m").exists()


def test_other_refusals(small, tmp_path):
    manifest = _manifest(tmp_path / "mix.json", {"demo/panda": 0.5})
    with pytest.raises(InputError) as excinfo:
        merge_datasets(tmp_path / "m", [small["a"], small["b"]], manifest=manifest)
    _one_line_error(excinfo, manifest, "no row with a weight for dataset 'demo/ur5'")
    with pytest.raises(InputError) as excinfo:
        merge_datasets(small["a"] / "sub", [small["a"], small["b"]])
    _one_line_error(excinfo, small["a"] / "sub", "overlaps the input")
    with pytest.raises(InputError) as excinfo:
        merge_datasets(tmp_path / "m", [small["a"], small["a"]])
    _one_line_error(excinfo, small["a"] / "meta/info.json", "given twice")
    with pytest.raises(InputError) as excinfo:
        merge_datasets(tmp_path / "m", [small["a"], tmp_path / "missing"])
    _one_line_error(excinfo, tmp_path / "missing/meta/info.json", "not a readable JSON file")


def test_an_export_with_the_old_camera_keys_is_refused_in_one_line(small, tmp_path):
    old = tmp_path / "old"
    subprocess.run(["cp", "-a", str(small["b"]), str(old)], check=True)
    info = json.loads((old / "meta/info.json").read_text())
    info["features"]["observation.camera.intrinsics"] = {"dtype": "float32", "shape": [4], "names": None}
    (old / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(InputError) as excinfo:
        merge_datasets(tmp_path / "m", [small["a"], old])
    _one_line_error(excinfo, old / "meta/info.json", "observation.camera.intrinsics", "rerun the export")
    assert not (tmp_path / "m").exists()


def test_a_failed_merge_leaves_the_previous_output(small, tmp_path):
    broken = tmp_path / "broken"
    subprocess.run(["cp", "-a", str(small["b"]), str(broken)], check=True)
    out = tmp_path / "merged"
    merge_datasets(out, [small["a"], broken])
    before = _sha(out / "meta/info.json")
    (broken / f"videos/{VIDEO_KEY}/chunk-000/file-000.mp4").unlink()
    with pytest.raises(InputError, match="is missing; meta/episodes references it"):
        merge_datasets(out, [small["a"], broken])
    assert _sha(out / "meta/info.json") == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "merged"]  # no temporary left


def test_the_command_line(small, tmp_path, capsys):
    manifest = _manifest(tmp_path / "mix.json", {"demo/panda": 0.375, "demo/ur5": 0.125})
    out = tmp_path / "merged"
    argv = ["merge-datasets", "--out", str(out), "--manifest", str(manifest), str(small["a"]), str(small["b"])]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert f"{out}: 9 episodes, 48 frames, 3 tasks" in printed and "demo/panda: 2 episodes x 3" in printed
    assert cli.main(["merge-datasets", "--out", str(out), str(small["a"]), str(tmp_path / "missing")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("ERROR ") and "\n" not in err


# -- with the real lerobot ----------------------------------------------------------------------

LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"


@pytest.mark.slow
def test_lerobot_loads_the_merge_frame_for_frame_and_trains_act_on_it(finished_run, tmp_path):
    from tests.test_lerobot_train import COMMON, LEROBOT_READY, LEROBOT_TRAIN, LOSS_LINE, POLICIES, STEPS

    if not LEROBOT_READY.is_file():
        pytest.skip("no lerobot environment: run `make lerobot-env` (needs FFmpeg)")
    exports = finished_run.repo / "data/export/synthetic"
    sources = {m: exports / m for m in ("viperx", "aloha_agilex")}
    rows = [manifests.dataset_entry(json.loads((p / "meta/info.json").read_text()), str(p)) for p in sources.values()]
    mix = manifests.MixSettings(
        ratios=[], robot_datasets=[{"name": "droid", "location": "/datasets/droid", "hours": 511.0}],
        total_frames=10**6, within_group_weighting="uniform",
    )  # fmt: skip
    manifest = tmp_path / "uniform.json"
    manifest.write_text(json.dumps(manifests.manifest({"name": "uniform", "ego2robot": 1, "robot": 1}, rows, mix)))
    out = tmp_path / "merged"
    start = time.monotonic()
    info = merge_datasets(out, list(sources.values()), manifest=manifest)
    merge_s = time.monotonic() - start
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    inputs = info["ego2robot"]["inputs"]
    print(
        f"merge: {merge_s:.2f} s, {size} bytes, {info['total_episodes']} episodes, {info['total_frames']} frames; "
        + ", ".join(f"{r['name']} x{r['repetition']} share {r['achieved_share']:.4f}" for r in inputs)
    )
    assert max(r["repetition"] for r in inputs) > 1  # the uniform weights repeat the smaller export

    # lerobot loads every merged frame; each equals its source frame as lerobot loads that
    episodes = _table(out / "meta/episodes").to_pylist()
    spec = [{"root": str(out), "repo_id": "local/merged", "indices": list(range(info["total_frames"]))}]
    spec += [
        {"root": str(p), "repo_id": f"local/{m}", "indices": list(range(json.loads((p / "meta/info.json").read_text())["total_frames"]))}
        for m, p in sources.items()
    ]  # fmt: skip
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    start = time.monotonic()
    proc = subprocess.run(
        [str(LEROBOT_PYTHON), str(REPO / "tests/lerobot_load.py"), "--batch", str(tmp_path / "spec.json")],
        capture_output=True, text=True, env=command_env(tmp_path / "cache"), cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    merged, *loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    load_s = time.monotonic() - start
    by_name = {f"synthetic/{m}": {it["index"]: it for it in got["items"]} for m, got in zip(sources, loaded)}
    assert merged["len"] == merged["total_frames"] == info["total_frames"]
    assert merged["total_episodes"] == info["total_episodes"] and merged["fps"] == info["fps"]
    src_episodes = {m: _table(p / "meta/episodes").to_pylist() for m, p in sources.items()}
    for item in merged["items"]:
        ep = episodes[item["episode_index"]]
        src_ep = src_episodes[ep["source_dataset"].split("/")[1]][ep["source_dataset_episode_index"]]
        src = by_name[ep["source_dataset"]][src_ep["dataset_from_index"] + item["frame_index"]]
        assert item["embodiment"] == src["embodiment"] == f"h2r_{ep['source_dataset'].split('/')[1]}"
        for key in ("observation.state", "action", "valid", "task", "timestamp", VIDEO_KEY):
            assert item[key] == src[key], (key, item["index"])
    assert {it["embodiment"] for it in merged["items"]} == {"h2r_viperx", "h2r_aloha_agilex"}

    # lerobot-train: 3 steps of the tiny ACT, offline
    work = tmp_path / "train"
    work.mkdir()
    blocked, connections = network_blocked_env(work / "network")
    env = {**command_env(work / "cache"), **blocked, "WANDB_MODE": "disabled"}
    command = [
        str(LEROBOT_TRAIN),
        "--dataset.repo_id=local/merged",
        f"--dataset.root={out}",
        "--policy.type=act",
        *COMMON,
        *POLICIES["act"][1],
        f"--output_dir={work / 'out'}",
    ]
    start = time.monotonic()
    proc = subprocess.run(
        command, stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env, cwd=work, timeout=600
    )
    train_s = time.monotonic() - start
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    checkpoint = work / "out/checkpoints" / f"{STEPS:06d}" / "pretrained_model"
    assert (checkpoint / "model.safetensors").is_file() and "End of training" in log
    assert connections.read_text() == ""
    losses = {int(s): float(v) for s, v in LOSS_LINE.findall(log)}
    assert sorted(losses) == list(range(1, STEPS + 1)) and all(math.isfinite(v) for v in losses.values()), log[-4000:]
    print(
        f"lerobot load of {len(merged['items'])} merged frames: {load_s:.1f} s; ACT {STEPS} steps: {train_s:.1f} s, {losses}"
    )
