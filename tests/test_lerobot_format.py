"""The LeRobot v3.0 writer: the files on disk (pyarrow, PyAV), then the real lerobot loading them.

Every frame is a flat colour that encodes its global index, and ``observation.state``
encodes it too, so a decoded frame and a loaded row can be matched to what was written.
The lerobot checks run ``tests/lerobot_load.py`` with ``.venv-lerobot/bin/python`` (all
three datasets at once) and skip when that interpreter is missing.
"""

from __future__ import annotations

import json
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ego2robot.errors import InputError, ShapeError
from ego2robot.export.lerobot.layout import ExportEpisode, FeatureSpec, VideoSettings
from ego2robot.export.lerobot.writer import write_dataset
from ego2robot.export.stage import ExportSettings
from tests.helpers import REPO
from tests.lerobot_load import command_env
from tests.shipped_settings import shipped_settings

LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
LOADER = REPO / "tests" / "lerobot_load.py"

W, H = 64, 48
SHIPPED = shipped_settings(ExportSettings)
# The shipped export knobs of write_dataset (the writer has no defaults of its own).
SHIPPED_FILES = {
    "chunks_size": SHIPPED.chunks_size,
    "data_files_size_in_mb": SHIPPED.data_files_size_in_mb,
    "video_files_size_in_mb": SHIPPED.video_files_size_in_mb,
}
VIDEO_KEY = "observation.images.ego"
LENGTHS = (7, 12, 9)
TASKS = ("pick up the cup", "open the drawer", "pick up the cup")
FEATURES = {
    "observation.state": FeatureSpec("float32", (14,), [f"s{i}" for i in range(14)]),
    "action": FeatureSpec("float32", (14,)),
    "valid": FeatureSpec("bool", (2,), ["left", "right"]),
    "embodiment": FeatureSpec("string", (1,)),
}
COLOUR_TOL = 8  # of 255: codec error on a flat colour


def colour(g: int) -> np.ndarray:
    """The flat RGB colour of global frame ``g``: neighbours differ by >= 47 in red."""
    return np.array([30 + (47 * g) % 190, 30 + (101 * g + 60) % 190, 30 + (149 * g + 120) % 190], np.uint8)


def state(g: int) -> np.ndarray:
    return (g + 0.01 * np.arange(14)).astype(np.float32)


def episodes(lengths=LENGTHS, noisy_first: bool = False) -> list[ExportEpisode]:
    """The test episodes; ``noisy_first`` adds ±25 noise to episode 0 (a much larger video)."""
    out, start = [], 0
    rng = np.random.default_rng(0)
    for e, n in enumerate(lengths):
        g = np.arange(start, start + n)
        noise = rng.integers(-25, 26, (n, H, W, 3)) if noisy_first and e == 0 else np.zeros((n, 1, 1, 3), int)

        def frames(g=g, noise=noise):
            for k, dn in zip(g, noise, strict=True):
                yield (colour(int(k)).astype(int) + dn).astype(np.uint8) * np.ones((H, W, 1), np.uint8)

        data = {
            "observation.state": np.stack([state(int(k)) for k in g]),
            "action": np.full((n, 14), -e, np.float32),
            "valid": np.stack([g % 2 == 0, g % 3 == 0], axis=1),
            "embodiment": np.array([f"h2r_robot{e}"] * n),
        }
        meta = {"source_episode": f"src-{e}", "source_start_frame": 5 * e, "l3_status": "pass"}
        out.append(ExportEpisode(frames, data, TASKS[e % len(TASKS)], meta))
        start += n
    return out


def write(root: Path, fps: float, noisy_first: bool = False, eps: list[ExportEpisode] | None = None, **kwargs) -> dict:
    """``write_dataset`` of ``eps`` (default: :func:`episodes`) with the shipped export knobs;
    ``kwargs`` override them."""
    return write_dataset(
        root,
        episodes(noisy_first=noisy_first) if eps is None else eps,
        fps=fps,
        video_key=VIDEO_KEY,
        features=FEATURES,
        width=W,
        height=H,
        **{"video": SHIPPED.video(), "robot_type": "panda", **SHIPPED_FILES, **kwargs},
    )


def _parquet_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("chunk-*/file-*.parquet"))


def read_dataset_summary(root: str | Path) -> dict:
    """What a written dataset holds, read with pyarrow only.

    Keys: total_episodes, total_frames, fps, features (sorted names), tasks (by task_index),
    episode_lengths (by episode_index), data_rows (rows over all data files), data_files,
    video_files ({video key: file count}).
    """
    root = Path(root)
    info_path = root / "meta/info.json"
    try:
        info = json.loads(info_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(info_path, f"not a readable info.json ({exc})") from exc
    episode_files = _parquet_files(root / "meta" / "episodes")
    data_files = _parquet_files(root / "data")
    if not episode_files or not data_files:
        raise InputError(root, "has no meta/episodes or data parquet file")
    episodes = pa.concat_tables([pq.read_table(p, columns=["episode_index", "length"]) for p in episode_files])
    order = np.argsort(np.asarray(episodes.column("episode_index")))
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pydict()
    by_index = sorted(zip(tasks["task_index"], tasks["__index_level_0__"], strict=True))
    videos = {
        key: len(list((root / "videos" / key).glob("chunk-*/file-*.mp4")))
        for key, ft in info["features"].items()
        if ft["dtype"] == "video"
    }
    return {
        "total_episodes": info["total_episodes"],
        "total_frames": info["total_frames"],
        "fps": info["fps"],
        "features": sorted(info["features"]),
        "tasks": [task for _, task in by_index],
        "episode_lengths": [int(v) for v in np.asarray(episodes.column("length"))[order]],
        "data_rows": sum(pq.read_metadata(p).num_rows for p in data_files),
        "data_files": len(data_files),
        "video_files": videos,
    }


def episodes_table(root: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(p) for p in sorted((root / "meta/episodes").glob("*/*.parquet"))])


def data_table(root: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(p) for p in sorted((root / "data").glob("*/*.parquet"))])


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, tuple[Path, dict]]:
    base = tmp_path_factory.mktemp("lerobot")
    return {
        "fps9": (base / "fps9", write(base / "fps9", 9, extra_info={"ego2robot": {"source": "test"}})),
        "fps7.5": (base / "fps7.5", write(base / "fps7.5", 7.5)),
        # h264 with B-frames (gop 30: negative dts); a 10 KiB limit that the noisy episode 0
        # (~20 KiB at crf 5) fills alone, so episodes 1 and 2 (~2 KiB each) share file 1
        "rolled": (
            base / "rolled",
            write(
                base / "rolled",
                9,
                noisy_first=True,
                video_files_size_in_mb=0.01,
                video=VideoSettings(codec="h264", pix_fmt=SHIPPED.pix_fmt, crf=5, gop=30),
            ),
        ),
    }


def check_files(root: Path, info: dict, fps: float, noisy_first: bool = False) -> None:
    total = sum(LENGTHS)
    summary = read_dataset_summary(root)
    assert summary["total_frames"] == summary["data_rows"] == total
    assert summary["episode_lengths"] == list(LENGTHS)
    assert summary["tasks"] == ["pick up the cup", "open the drawer"]
    assert summary["features"] == sorted(
        [*FEATURES, VIDEO_KEY, "timestamp", "frame_index", "episode_index", "index", "task_index"]
    )
    assert summary["fps"] == fps and info["fps"] == fps and type(info["fps"]) is type(fps)

    data = data_table(root)
    assert data.schema.field("observation.state").type == pa.list_(pa.float32(), 14)
    assert data.schema.field("valid").type == pa.list_(pa.bool_(), 2)
    assert data.schema.field("embodiment").type == pa.string()
    assert data.schema.field("timestamp").type == pa.float32()
    frame_index = np.concatenate([np.arange(n) for n in LENGTHS])
    np.testing.assert_array_equal(data["index"].to_numpy(), np.arange(total))
    np.testing.assert_array_equal(data["frame_index"].to_numpy(), frame_index)
    np.testing.assert_array_equal(data["episode_index"].to_numpy(), np.repeat(np.arange(3), LENGTHS))
    np.testing.assert_array_equal(data["task_index"].to_numpy(), np.repeat([0, 1, 0], LENGTHS))
    np.testing.assert_array_equal(data["timestamp"].to_numpy(), (frame_index / fps).astype(np.float32))
    np.testing.assert_array_equal(
        np.stack(data["observation.state"].to_numpy(zero_copy_only=False)), np.stack([state(g) for g in range(total)])
    )
    assert data["embodiment"].to_pylist()[LENGTHS[0]] == "h2r_robot1"

    eps = episodes_table(root)
    assert eps["tasks"].to_pylist() == [[t] for t in TASKS]
    assert eps["source_episode"].to_pylist() == ["src-0", "src-1", "src-2"]
    assert eps["dataset_to_index"].to_pylist() == np.cumsum(LENGTHS).tolist()
    assert len(eps[f"stats/{VIDEO_KEY}/mean"][0].as_py()) == 3
    assert np.shape(eps[f"stats/{VIDEO_KEY}/mean"][0].as_py()) == (3, 1, 1)
    assert eps["stats/observation.state/count"].to_pylist() == [[n] for n in LENGTHS]
    assert "stats/embodiment/mean" not in eps.column_names

    # every video file: pts exactly k / fps, frame k the colour of the frame written there
    rate = Fraction(fps).limit_denominator(1001)
    files: dict[tuple[int, int], list[int]] = {}
    for e, row in enumerate(eps.to_pylist()):
        start = sum(LENGTHS[:e])
        key = (row[f"videos/{VIDEO_KEY}/chunk_index"], row[f"videos/{VIDEO_KEY}/file_index"])
        position = len(files.setdefault(key, []))
        assert row[f"videos/{VIDEO_KEY}/from_timestamp"] == pytest.approx(position / fps, abs=1e-9)
        assert row[f"videos/{VIDEO_KEY}/to_timestamp"] == pytest.approx((position + LENGTHS[e]) / fps, abs=1e-9)
        files[key] += range(start, start + LENGTHS[e])
    assert summary["video_files"][VIDEO_KEY] == len(files)
    for (chunk, file), globals_ in files.items():
        path = root / info["video_path"].format(video_key=VIDEO_KEY, chunk_index=chunk, file_index=file)
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            decoded = [(f.pts * stream.time_base, f.to_ndarray(format="rgb24")) for f in container.decode(stream)]
            assert stream.average_rate == rate
        assert len(decoded) == len(globals_)
        for k, ((time, pixels), g) in enumerate(zip(decoded, globals_, strict=True)):
            assert time == k / rate
            mean = pixels.reshape(-1, 3).mean(axis=0)
            assert np.abs(mean - colour(g)).max() <= COLOUR_TOL, (path.name, k, mean, colour(g))

    stats = json.loads((root / "meta/stats.json").read_text())
    assert "embodiment" not in stats
    states = np.stack([state(g) for g in range(total)])
    np.testing.assert_allclose(stats["observation.state"]["mean"], states.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["std"], states.std(axis=0), rtol=1e-5)
    np.testing.assert_allclose(stats["observation.state"]["min"], states.min(axis=0))
    assert stats["observation.state"]["count"] == [total]
    assert set(stats["observation.state"]) == {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    assert np.shape(stats[VIDEO_KEY]["mean"]) == (3, 1, 1)
    pixels = np.concatenate([np.stack(list(ep.frames())) for ep in episodes(noisy_first=noisy_first)])
    np.testing.assert_allclose(np.ravel(stats[VIDEO_KEY]["mean"]), pixels.reshape(-1, 3).mean(axis=0) / 255)
    assert stats["frame_index"]["max"] == [max(LENGTHS) - 1]


def test_files_on_disk(datasets):
    root, info = datasets["fps9"]
    assert info == json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["robot_type"] == "panda"
    assert info["total_episodes"] == 3 and info["total_tasks"] == 2 and info["splits"] == {"train": "0:3"}
    assert info["ego2robot"] == {"source": "test"}
    video = info["features"][VIDEO_KEY]
    assert video["shape"] == [H, W, 3] and video["names"] == ["height", "width", "channels"]
    assert video["info"]["video.codec"] == "av1" and video["info"]["video.fps"] == 9
    assert info["features"]["valid"] == {"dtype": "bool", "shape": [2], "names": ["left", "right"]}
    tasks_meta = json.loads(pq.read_schema(root / "meta/tasks.parquet").metadata[b"pandas"])
    assert tasks_meta["index_columns"] == ["__index_level_0__"]
    assert not list(root.parent.glob(".fps9.tmp-*")), "the temporary folder is renamed away"
    check_files(root, info, 9)


def test_files_non_integer_fps_and_roll_over(datasets):
    root, info = datasets["fps7.5"]
    check_files(root, info, 7.5)
    root, info = datasets["rolled"]
    assert info["features"][VIDEO_KEY]["info"]["video.codec"] == "h264"
    eps = episodes_table(root)
    assert eps[f"videos/{VIDEO_KEY}/file_index"].to_pylist() == [0, 1, 1]
    assert eps[f"videos/{VIDEO_KEY}/from_timestamp"].to_pylist()[2] == pytest.approx(LENGTHS[1] / 9)
    check_files(root, info, 9, noisy_first=True)


def test_zero_episodes_skeleton(tmp_path):
    info = write(tmp_path / "empty", 30, eps=[], robot_type=None)
    assert info["total_episodes"] == info["total_frames"] == info["total_tasks"] == 0
    summary = read_dataset_summary(tmp_path / "empty")
    assert summary["episode_lengths"] == [] and summary["data_rows"] == 0
    assert summary["video_files"] == {VIDEO_KEY: 0}
    schema = pq.read_schema(tmp_path / "empty/data/chunk-000/file-000.parquet")
    assert schema.field("observation.state").type == pa.list_(pa.float32(), 14)
    assert (
        "videos/observation.images.ego/from_timestamp"
        in pq.read_schema(tmp_path / "empty/meta/episodes/chunk-000/file-000.parquet").names
    )


@pytest.mark.parametrize(
    ("change", "error", "words"),
    [
        (
            lambda ep: ep.data.update(action=np.zeros((len(ep.data["action"]), 13), np.float32)),
            ShapeError,
            ["data['action']", "(n, 14)", "13)"],
        ),
        (lambda ep: ep.data.update(valid=ep.data["valid"][:-1]), ShapeError, ["data['valid']", "rows"]),
        (lambda ep: ep.data.pop("embodiment"), InputError, ["missing ['embodiment']"]),
        (lambda ep: ep.metadata.update(length=3), InputError, ["metadata key 'length'"]),
        (
            lambda ep: setattr(ep, "frames", lambda: iter([np.zeros((H, W, 3), np.uint8)])),
            ShapeError,
            ["frames", "7 frames", "(1,)"],
        ),
        (
            lambda ep: setattr(ep, "frames", lambda: iter([np.zeros((H, W + 2, 3), np.uint8)])),
            ShapeError,
            ["frame 0", f"({H}, {W}, 3)"],
        ),
    ],
)
def test_bad_episode_names_key_and_writes_nothing(tmp_path, change, error, words):
    eps = episodes()
    change(eps[0])
    with pytest.raises(error) as exc:
        write(tmp_path / "ds", 9, eps=eps, robot_type=None)
    assert all(w in str(exc.value) for w in ["episode 0", *words]), str(exc.value)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- the real lerobot


def probe_indices() -> list[int]:
    """First frame, the middle of episodes 1 and 2, the last frame."""
    starts = np.cumsum((0, *LENGTHS))
    return [0, int(starts[1] + LENGTHS[1] // 2), int(starts[2] + LENGTHS[2] // 2), int(starts[-1] - 1)]


@pytest.fixture(scope="module")
def loaded(datasets, tmp_path_factory) -> dict[str, dict]:
    """What lerobot 0.4.4 reads from each dataset (the loaders run side by side)."""
    if not (LEROBOT_PYTHON.parent.parent / ".lerobot-installed").exists():
        pytest.skip("no complete lerobot environment at .venv-lerobot (`make lerobot-env`, needs FFmpeg)")
    cache = tmp_path_factory.mktemp("hf-cache")
    procs = {
        name: subprocess.Popen(
            [str(LEROBOT_PYTHON), str(LOADER), str(root), f"local/{name}", *map(str, probe_indices())],
            env=command_env(cache / name),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, (root, _) in datasets.items()
    }
    out = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=180)
        assert proc.returncode == 0, f"lerobot could not load {name}:\n{stderr[-4000:]}"
        out[name] = json.loads(stdout.strip().splitlines()[-1])
    return out


@pytest.mark.parametrize("name", ["fps9", "fps7.5", "rolled"])
def test_lerobot_loads(loaded, name):
    fps = 7.5 if name == "fps7.5" else 9
    got = loaded[name]
    assert got["len"] == got["total_frames"] == sum(LENGTHS)
    assert got["fps"] == fps and got["total_episodes"] == len(LENGTHS)
    assert got["features"] == sorted(
        [*FEATURES, VIDEO_KEY, "timestamp", "frame_index", "episode_index", "index", "task_index"]
    )
    starts = np.cumsum((0, *LENGTHS))
    for item in got["items"]:
        g = item["index"]
        e = int(np.searchsorted(starts, g, side="right") - 1)
        k = g - int(starts[e])
        assert (item["episode_index"], item["frame_index"], item["task_index"]) == (e, k, [0, 1, 0][e])
        assert item["timestamp"] == pytest.approx(k / fps, abs=1e-6)
        assert item["task"] == TASKS[e]
        assert item["embodiment"] == f"h2r_robot{e}"
        assert item["valid"] == [g % 2 == 0, g % 3 == 0]
        np.testing.assert_allclose(item["observation.state"], state(g), rtol=1e-7)
        frame = item[VIDEO_KEY]
        assert frame["shape"] == [3, H, W]
        np.testing.assert_allclose(np.array(frame["mean"]) * 255, colour(g), atol=COLOUR_TOL, err_msg=f"{name} {g}")
