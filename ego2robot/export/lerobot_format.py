"""A writer of LeRobot dataset format v3.0 (the layout lerobot 0.4.4 loads), on pyarrow and PyAV.

No lerobot, pandas or ``datasets`` import: the files are built by hand to match what
``lerobot.datasets.lerobot_dataset.LeRobotDataset`` reads. The layout under ``out_dir``::

    meta/info.json                    codebase_version "v3.0", totals, fps, path templates, features
    meta/stats.json                   per feature: min, max, mean, std, count, q01 q10 q50 q90 q99
    meta/tasks.parquet                one row per distinct task: task_index, the task string as the
                                      pandas index (``__index_level_0__`` + pandas schema metadata)
    meta/episodes/chunk-CCC/file-FFF.parquet
                                      one row per episode: episode_index, tasks, length,
                                      data/{chunk,file}_index, dataset_{from,to}_index,
                                      videos/<key>/{chunk_index,file_index,from_timestamp,to_timestamp},
                                      the episode's metadata columns, stats/<feature>/<stat>,
                                      meta/episodes/{chunk,file}_index
    data/chunk-CCC/file-FFF.parquet   one row per frame: the features (a (k,) feature with k > 1 is a
                                      fixed-size list, a (1,) feature a scalar), timestamp (float32,
                                      frame_index / fps), frame_index, episode_index, index (global),
                                      task_index
    videos/<key>/chunk-CCC/file-FFF.mp4
                                      episodes back to back at a constant frame rate: frame k of a
                                      file has pts exactly k / fps (time base 1 / fps)

Episodes go to the current data (video) file until it holds ``data_files_size_in_mb``
(``video_files_size_in_mb``); the check runs between episodes, as lerobot's does, so a file
can overshoot by one episode. A chunk folder holds ``chunks_size`` files. An episode's
``from_timestamp`` is the file position of its first frame / fps and ``to_timestamp`` is
``from_timestamp + length / fps``; lerobot's decoder looks frame ``round((from_timestamp +
timestamp) * fps)`` up and wants its pts within 1e-4 s, which the exact pts guarantee.

Each episode is encoded on its own (a keyframe at its start) into a temporary mp4, then its
packets are copied into the dataset file with their timestamps shifted (what lerobot's
``concatenate_video_files`` does); that makes the file-size check exact and deterministic.

The frame rate is stored as the rational the video container holds
(:func:`ego2robot.io.video.fps_fraction`: 7.5 is 15/2, 29.97 is 2997/100, 29.97003 becomes
30000/1001): ``info.json`` gives an int when it is integral, else that rational as a float,
and every timestamp derives from it.

Statistics follow ``lerobot.datasets.compute_stats``: per episode (in the episodes table) and
aggregated over episodes (``stats.json``: count-weighted mean, pooled variance, the min of the
mins, the max of the maxes, count-weighted mean of the episode quantiles). Numeric features
get per-dimension lists (bool ones as 0/1 floats), string features none. The video feature
gets per-channel values in [0, 1] with shape (3, 1, 1), computed exactly from 256-bin
histograms over every frame of the episode (lerobot samples max(100, n ** 0.75) of them).

Zero episodes give a skeleton: ``info.json`` with ``total_episodes`` 0 and empty ``splits``,
empty data, episodes and tasks tables with their schemas, no video file and no
``stats.json`` (the empty Parquet files have no row group). pyarrow and pandas read it, but
lerobot 0.4.4 cannot load a dataset without episodes, this one or its own: ``datasets``
refuses a Parquet input without rows ("Instruction 'train' corresponds to no data"), so
``LeRobotDatasetMetadata`` fails on the episodes table, and ``LeRobotDataset`` also takes
an empty data table for a missing local copy and tries the Hub.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ego2robot.errors import ConfigError, InputError, ShapeError
from ego2robot.io.atomic import atomic_dir
from ego2robot.io.video import X264_PARAMS, fps_fraction, yuv420p_frame
from ego2robot.progress import progress

CODEBASE_VERSION = "v3.0"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
TASKS_PATH = "meta/tasks.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"

#: lerobot's DEFAULT_FEATURES: the per-frame columns every dataset has.
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
#: the keys of info.json that the writer fills (extra_info must not shadow them)
INFO_KEYS = ("codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
             "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path",
             "features")  # fmt: skip
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)

_ARROW_TYPES = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(),
                "string": pa.string()}  # fmt: skip
#: VideoSettings.codec -> (PyAV encoder, the codec name lerobot's get_video_info records)
_ENCODERS = {"av1": ("libsvtav1", "av1"), "h264": ("libx264", "h264")}
_EPISODE_COLUMNS = ("episode_index", "tasks", "length", "dataset_from_index", "dataset_to_index")
_PARQUET_OPTIONS = {"compression": "snappy", "use_dictionary": True}


@dataclass
class FeatureSpec:
    """A per-frame feature: numpy dtype name (or ``"string"``), shape (1-D) and dimension names."""

    dtype: str
    shape: tuple[int, ...]
    names: list[str] | None = None


@dataclass
class ExportEpisode:
    """One episode to write.

    ``frames()`` yields its RGB frames, (H, W, 3) uint8, in order (it is called once);
    ``data[key]`` is (n, *shape) per feature (a ``"string"`` feature: n strings; a (1,)
    feature may also be (n,)); ``metadata`` holds extra scalar columns (str, int, float,
    bool) of the episodes table, the same keys for every episode.
    """

    frames: Callable[[], Iterable[np.ndarray]]
    data: dict[str, np.ndarray]
    task: str
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass
class VideoSettings:
    """Video encoding: ``codec`` "av1" (libsvtav1) or "h264" (libx264).

    ``gop`` is the keyframe interval (lerobot uses 2, so a random frame costs at most one
    extra decode); ``preset`` is the encoder's (libsvtav1: a number, default 12 as lerobot;
    libx264: a name, default the encoder's own).
    """

    codec: str = "av1"
    pix_fmt: str = "yuv420p"
    crf: int = 30
    gop: int = 2
    preset: str | None = None


# ---------------------------------------------------------------- validation and columns


def _check_features(features: dict[str, FeatureSpec], video_key: str) -> None:
    for key in [*features, video_key]:
        if "/" in key:
            raise ConfigError(f"features.{key}", "a LeRobot feature name must not contain '/'")
        if key in DEFAULT_FEATURES:
            raise ConfigError(f"features.{key}", "is one of lerobot's default features, written by the writer")
    if video_key in features:
        raise ConfigError(f"features.{video_key}", "is the video key; it must not be a data feature too")
    for key, spec in features.items():
        if spec.dtype not in _ARROW_TYPES:
            raise ConfigError(f"features.{key}.dtype", f"{spec.dtype!r} is not one of {sorted(_ARROW_TYPES)}")
        shape = tuple(spec.shape)
        if len(shape) != 1 or shape[0] < 1:
            raise ShapeError(f"features.{key}.shape", "(k,) with k >= 1", shape)
        if spec.dtype == "string" and shape != (1,):
            raise ShapeError(f"features.{key}.shape", "(1,) for a string feature", shape)
        if spec.names is not None and len(spec.names) != shape[0]:
            raise ShapeError(f"features.{key}.names", f"({shape[0]},) names", (len(spec.names),))


def _arrow_type(spec: FeatureSpec) -> pa.DataType:
    base = _ARROW_TYPES[spec.dtype]
    return base if tuple(spec.shape) == (1,) else pa.list_(base, spec.shape[0])


def _data_schema(features: dict[str, FeatureSpec]) -> pa.Schema:
    fields = [pa.field(key, _arrow_type(spec)) for key, spec in features.items()]
    fields += [pa.field(key, _ARROW_TYPES[ft["dtype"]]) for key, ft in DEFAULT_FEATURES.items()]
    return pa.schema(fields)


def _episode_arrays(ep: ExportEpisode, features: dict[str, FeatureSpec], where: str) -> tuple[int | None, dict]:
    """The episode's data as (n, k) arrays ((n,) for (1,) features, a list for strings); n."""
    missing = [key for key in features if key not in ep.data]
    extra = [key for key in ep.data if key not in features]
    if missing or extra:
        raise InputError(where, f"data keys differ from the features: missing {missing}, not declared {extra}")
    n: int | None = None
    out: dict[str, Any] = {}
    for key, spec in features.items():
        k = spec.shape[0]
        if spec.dtype == "string":
            values = np.asarray(ep.data[key], dtype=object)
            if values.ndim == 2 and values.shape[1] == 1:
                values = values[:, 0]
            if values.ndim != 1:
                raise ShapeError(f"{where}: data['{key}']", "(n,) strings", values.shape)
            if not all(isinstance(v, str) for v in values):
                raise InputError(where, f"data['{key}'] is a string feature but holds non-string values")
            array: Any = [str(v) for v in values]
            length = len(array)
        else:
            array = np.asarray(ep.data[key])
            if k == 1 and array.ndim == 2 and array.shape[1] == 1:
                array = array[:, 0]
            expected = (k,) if k > 1 else ()
            if array.ndim != 1 + len(expected) or array.shape[1:] != expected:
                raise ShapeError(f"{where}: data['{key}']", f"(n, {k})" if k > 1 else "(n,) or (n, 1)", array.shape)
            array = array.astype(spec.dtype, copy=False)
            length = len(array)
        if n is None:
            n = length
        elif length != n:
            raise ShapeError(f"{where}: data['{key}']", f"{n} rows like the other features", np.shape(ep.data[key]))
        out[key] = array
    return n, out


def _episode_metadata(ep: ExportEpisode, where: str, first_row: dict[str, Any] | None) -> dict[str, Any]:
    """The episode's metadata columns, checked: scalars, no writer column, episode 0's keys."""
    out = {}
    for key, value in ep.metadata.items():
        if key in _EPISODE_COLUMNS or "/" in key:  # the writer's own columns are the ones with a '/'
            raise InputError(where, f"metadata key '{key}' is a column name the writer uses or holds '/'")
        if isinstance(value, np.generic):
            value = value.item()
        if value is not None and not isinstance(value, str | int | float | bool):
            raise InputError(where, f"metadata['{key}'] is a {type(value).__name__}, not a scalar")
        out[key] = value
    if first_row is not None:
        expected = sorted(k for k in first_row if k not in _EPISODE_COLUMNS and "/" not in k)
        if sorted(out) != expected:
            raise InputError(where, f"metadata keys {sorted(out)} differ from episode 0's {expected}")
    return out


def _column(values: Any, spec: FeatureSpec) -> pa.Array:
    if spec.dtype == "string":
        return pa.array(values, pa.string())
    if tuple(spec.shape) == (1,):
        return pa.array(values, _ARROW_TYPES[spec.dtype])
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), _ARROW_TYPES[spec.dtype])
    return pa.FixedSizeListArray.from_arrays(flat, spec.shape[0])


# ---------------------------------------------------------------- statistics


def _vector_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """min, max, mean, std, count and quantiles per dimension of (n, k) values."""
    values = np.asarray(values, dtype=np.float64)
    stats = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)], dtype=np.int64),
    }
    quantiles = np.quantile(values, QUANTILES, axis=0)
    stats.update({key: quantiles[i] for i, key in enumerate(QUANTILE_KEYS)})
    return stats


def _histogram_stats(hist: np.ndarray, num_frames: int) -> dict[str, np.ndarray]:
    """Per-channel stats in [0, 1], shape (3, 1, 1), of a (3, 256) uint8 histogram."""
    levels = np.arange(256, dtype=np.float64)
    total = hist.sum(axis=1).astype(np.float64)
    mean = (hist * levels).sum(axis=1) / total
    var = np.maximum((hist * levels**2).sum(axis=1) / total - mean**2, 0.0)
    present = hist > 0
    cdf = np.cumsum(hist, axis=1)
    stats = {
        "min": np.argmax(present, axis=1).astype(np.float64),
        "max": 255.0 - np.argmax(present[:, ::-1], axis=1),
        "mean": mean,
        "std": np.sqrt(var),
    }
    for q, key in zip(QUANTILES, QUANTILE_KEYS, strict=True):
        stats[key] = np.array([np.searchsorted(cdf[c], q * total[c]) for c in range(3)], dtype=np.float64)
    out = {key: (value / 255.0).reshape(3, 1, 1) for key, value in stats.items()}
    out["count"] = np.array([num_frames], dtype=np.int64)
    return out


def _aggregate(stats_list: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """lerobot's aggregate_feature_stats: combine per-episode stats of one feature."""
    means = np.stack([s["mean"] for s in stats_list])
    variances = np.stack([s["std"] ** 2 for s in stats_list])
    counts = np.stack([s["count"] for s in stats_list]).astype(np.float64)
    total = counts.sum(axis=0)
    while counts.ndim < means.ndim:
        counts = np.expand_dims(counts, axis=-1)
    mean = (means * counts).sum(axis=0) / total
    variance = ((variances + (means - mean) ** 2) * counts).sum(axis=0) / total
    out = {
        "min": np.min(np.stack([s["min"] for s in stats_list]), axis=0),
        "max": np.max(np.stack([s["max"] for s in stats_list]), axis=0),
        "mean": mean,
        "std": np.sqrt(variance),
        "count": total.astype(np.int64),
    }
    for key in QUANTILE_KEYS:
        out[key] = (np.stack([s[key] for s in stats_list]) * counts).sum(axis=0) / total
    return out


# ---------------------------------------------------------------- files


def _advance(chunk_index: int, file_index: int, chunks_size: int) -> tuple[int, int]:
    """lerobot's update_chunk_file_indices."""
    return (chunk_index + 1, 0) if file_index == chunks_size - 1 else (chunk_index, file_index + 1)


def _write_empty(path: Path, schema: pa.Schema) -> None:
    """A Parquet file with ``schema`` and no row group (``datasets`` fails on a 0-row row group)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.ParquetWriter(path, schema, **_PARQUET_OPTIONS).close()


class _RollingParquet:
    """Appends per-episode tables to data/chunk-CCC/file-FFF.parquet, rolling by size like lerobot."""

    def __init__(self, root: Path, schema: pa.Schema, limit_mb: float, chunks_size: int) -> None:
        self.root, self.schema, self.limit_mb, self.chunks_size = root, schema, limit_mb, chunks_size
        self.chunk_index = self.file_index = 0
        self.writer: pq.ParquetWriter | None = None
        self.path: Path | None = None
        self.rows_in_file = 0

    def _path(self) -> Path:
        return self.root / DATA_PATH.format(chunk_index=self.chunk_index, file_index=self.file_index)

    def write(self, table: pa.Table) -> tuple[int, int]:
        if self.writer is not None:
            size_mb = self.path.stat().st_size / 2**20
            per_row = size_mb / self.rows_in_file if self.rows_in_file else 0.0
            if size_mb + per_row * table.num_rows >= self.limit_mb:
                self.close()
                self.chunk_index, self.file_index = _advance(self.chunk_index, self.file_index, self.chunks_size)
        if self.writer is None:
            self.path = self._path()
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(self.path, self.schema, **_PARQUET_OPTIONS)
            self.rows_in_file = 0
        self.writer.write_table(table)
        self.rows_in_file += table.num_rows
        return self.chunk_index, self.file_index

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    def finish(self) -> None:
        """Close; with nothing written, leave one empty file with the schema (lerobot globs one)."""
        if self.path is None:
            _write_empty(self._path(), self.schema)
        self.close()


def _encode_episode(path: Path, frames: Iterable[np.ndarray], rate: Fraction, width: int, height: int,
                    settings: VideoSettings, where: str) -> tuple[int, np.ndarray]:  # fmt: skip
    """Encode one episode to ``path`` (pts = frame number, time base 1 / rate).

    Returns the frame count and the (3, 256) per-channel histogram of all its frames.
    """
    encoder = _ENCODERS[settings.codec][0]
    # A fixed single thread: encoders' output depends on their thread count (deterministic
    # datasets whatever machine or SLURM allocation wrote them).
    options = {"g": str(settings.gop), "crf": str(settings.crf), "threads": "1"}
    if encoder == "libsvtav1":
        options["preset"] = str(settings.preset) if settings.preset is not None else "12"
        options["svtav1-params"] = "lp=1"
        os.environ.setdefault("SVT_LOG", "1")  # errors only: SVT-AV1 prints a banner per encoder
    elif settings.preset is not None:
        options["preset"] = str(settings.preset)
    if encoder == "libx264":
        options["x264-params"] = X264_PARAMS  # deterministic output (ego2robot.io.video)
    hist = np.zeros(3 * 256, dtype=np.int64)
    offsets = np.array([0, 256, 512], dtype=np.intp)
    count = 0
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream(encoder, rate=rate)
        stream.width, stream.height = width, height
        stream.pix_fmt = settings.pix_fmt
        stream.time_base = 1 / rate
        stream.options = options
        for frame in frames:
            frame = np.asarray(frame)
            if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
                raise ShapeError(f"{where}: frame {count}", f"({height}, {width}, 3) uint8", frame.shape)
            hist += np.bincount((frame.reshape(-1, 3) + offsets).ravel(), minlength=3 * 256)
            video_frame = yuv420p_frame(frame)
            video_frame.pts = count
            for packet in stream.encode(video_frame):
                container.mux(packet)
            count += 1
        if count:
            for packet in stream.encode():
                container.mux(packet)
    return count, hist.reshape(3, 256)


class _VideoFiles:
    """Concatenates episode mp4s into videos/<key>/chunk-CCC/file-FFF.mp4 by copying packets."""

    def __init__(self, root: Path, video_key: str, rate: Fraction, limit_mb: float, chunks_size: int) -> None:
        self.root, self.video_key, self.rate = root, video_key, rate
        self.limit_mb, self.chunks_size = limit_mb, chunks_size
        self.chunk_index = self.file_index = 0
        self.container: av.container.OutputContainer | None = None
        self.stream: av.video.stream.VideoStream | None = None
        self.position = 0  # frames in the current file
        self.size_mb = 0.0  # packet bytes in the current file

    def append(self, episode_path: Path, num_frames: int) -> tuple[int, int, float, float]:
        """Add an encoded episode; return (chunk_index, file_index, from_timestamp, to_timestamp)."""
        episode_mb = episode_path.stat().st_size / 2**20
        if self.container is not None and self.size_mb + episode_mb >= self.limit_mb:
            self.close()
            self.chunk_index, self.file_index = _advance(self.chunk_index, self.file_index, self.chunks_size)
        if self.container is None:
            path = self.root / VIDEO_PATH.format(video_key=self.video_key, chunk_index=self.chunk_index,
                                                 file_index=self.file_index)  # fmt: skip
            path.parent.mkdir(parents=True, exist_ok=True)
            self.container = av.open(str(path), mode="w", format="mp4", options={"movflags": "faststart"})
            self.stream, self.position, self.size_mb = None, 0, 0.0
        frame_tb = 1 / self.rate
        with av.open(str(episode_path), mode="r") as source:
            src = source.streams.video[0]
            if self.stream is None:
                self.stream = self.container.add_stream_from_template(template=src, opaque=True)
                self.stream.time_base = frame_tb
            for packet in source.demux(src):
                if packet.dts is None:  # the demuxer's flush packet
                    continue
                pts, dts = (Fraction(t) * src.time_base * self.rate for t in (packet.pts, packet.dts))
                if pts.denominator != 1 or dts.denominator != 1:
                    raise InputError(episode_path, f"packet at pts {packet.pts} is not on the {self.rate} fps grid")
                packet.pts, packet.dts = int(pts) + self.position, int(dts) + self.position
                packet.duration = 1
                packet.time_base = frame_tb
                packet.stream = self.stream
                self.container.mux(packet)
        start = self.position
        self.position += num_frames
        self.size_mb += episode_mb
        return self.chunk_index, self.file_index, float(start / self.rate), float(self.position / self.rate)

    def close(self) -> None:
        if self.container is not None:
            self.container.close()
            self.container = None


def _tasks_table(tasks: dict[str, int]) -> pa.Table:
    """meta/tasks.parquet as pandas writes ``DataFrame({"task_index": ...}, index=tasks)``."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],  # fmt: skip
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},  # fmt: skip
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
             "metadata": None},  # fmt: skip
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("__index_level_0__", pa.string())],
                       metadata={b"pandas": json.dumps(pandas_meta).encode()})  # fmt: skip
    return pa.table({"task_index": list(tasks.values()), "__index_level_0__": list(tasks)}, schema=schema)


def _stats_lists(stats: dict[str, np.ndarray]) -> dict[str, Any]:
    return {key: value.tolist() for key, value in stats.items()}


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _write_episodes(root: Path, rows: list[dict[str, Any]], video_key: str, limit_mb: float,
                    chunks_size: int) -> None:  # fmt: skip
    """meta/episodes/chunk-CCC/file-FFF.parquet, split so a file stays under ``limit_mb``."""
    base = [pa.field("episode_index", pa.int64()), pa.field("tasks", pa.list_(pa.string())),
            pa.field("length", pa.int64()), pa.field("data/chunk_index", pa.int64()),
            pa.field("data/file_index", pa.int64()), pa.field("dataset_from_index", pa.int64()),
            pa.field("dataset_to_index", pa.int64()), pa.field(f"videos/{video_key}/chunk_index", pa.int64()),
            pa.field(f"videos/{video_key}/file_index", pa.int64()),
            pa.field(f"videos/{video_key}/from_timestamp", pa.float64()),
            pa.field(f"videos/{video_key}/to_timestamp", pa.float64())]  # fmt: skip
    tail = [pa.field("meta/episodes/chunk_index", pa.int64()), pa.field("meta/episodes/file_index", pa.int64())]
    if not rows:
        path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_empty(path, pa.schema(base + tail))
        return
    try:
        table = pa.Table.from_pylist(rows)
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise InputError(root / "meta/episodes", f"episode metadata columns disagree in type ({exc})") from exc
    known = {f.name for f in base}
    columns = {f.name: table.column(f.name).cast(f.type) for f in base}
    columns.update({name: table.column(name) for name in table.column_names if name not in known})
    per_row = max(table.nbytes / table.num_rows, 1.0)
    rows_per_file = max(1, int(limit_mb * 2**20 // per_row))
    chunk_index = file_index = 0
    for start in range(0, table.num_rows, rows_per_file):
        piece = pa.table({name: col.slice(start, rows_per_file) for name, col in columns.items()})
        piece = piece.append_column(tail[0], pa.array([chunk_index] * piece.num_rows, pa.int64()))
        piece = piece.append_column(tail[1], pa.array([file_index] * piece.num_rows, pa.int64()))
        path = root / EPISODES_PATH.format(chunk_index=chunk_index, file_index=file_index)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(piece, path, **_PARQUET_OPTIONS)
        chunk_index, file_index = _advance(chunk_index, file_index, chunks_size)


def _fps_value(rate: Fraction) -> int | float:
    return int(rate) if rate.denominator == 1 else float(rate)


def _feature_info(features: dict[str, FeatureSpec], video_key: str, width: int, height: int, rate: Fraction,
                  video: VideoSettings) -> dict[str, Any]:  # fmt: skip
    video_info = {
        "video.height": height, "video.width": width, "video.codec": _ENCODERS[video.codec][1],
        "video.pix_fmt": video.pix_fmt, "video.is_depth_map": False, "video.fps": _fps_value(rate),
        "video.channels": 3, "has_audio": False,
    }  # fmt: skip
    out: dict[str, Any] = {
        video_key: {"dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
                    "info": video_info},  # fmt: skip
    }
    for key, spec in features.items():
        out[key] = {"dtype": spec.dtype, "shape": list(spec.shape),
                    "names": list(spec.names) if spec.names is not None else None}  # fmt: skip
    out.update({key: dict(ft) for key, ft in DEFAULT_FEATURES.items()})
    return out


# ---------------------------------------------------------------- the writer


def write_dataset(
    out_dir: str | Path,
    episodes: Iterable[ExportEpisode],
    *,
    fps: float,
    video_key: str,
    features: dict[str, FeatureSpec],
    width: int,
    height: int,
    video: VideoSettings,
    robot_type: str | None = None,
    chunks_size: int = 1000,
    data_files_size_in_mb: float = 100,
    video_files_size_in_mb: float = 200,
    extra_info: dict | None = None,
) -> dict:
    """Write a LeRobot v3.0 dataset to ``out_dir`` (layout in the module docstring); return info.json.

    One video feature ``video_key`` of ``width`` × ``height`` frames plus the per-frame
    ``features``. The dataset is built in a temporary folder beside ``out_dir`` and renamed
    into place when complete (an existing ``out_dir`` is replaced whole). ``extra_info``
    keys are added at the top level of info.json; they must not shadow its own keys.

    Raises :class:`ShapeError` when a data array or frame disagrees with its FeatureSpec, the
    frame size or the episode's frame count; :class:`InputError` for missing or undeclared
    data keys, reserved metadata keys; :class:`ConfigError` for bad features or settings.
    """
    _check_features(features, video_key)
    if video.codec not in _ENCODERS:
        raise ConfigError("video.codec", f"{video.codec!r} is not one of {sorted(_ENCODERS)}")
    if width < 1 or height < 1 or (video.pix_fmt.startswith("yuv420") and (width % 2 or height % 2)):
        raise ShapeError("video frame size", f"positive (height, width), even for {video.pix_fmt}", (height, width))
    if chunks_size < 1 or data_files_size_in_mb <= 0 or video_files_size_in_mb <= 0:
        raise ConfigError("chunks_size / *_files_size_in_mb", "must be positive")
    rate = fps_fraction(fps)
    if rate <= 0:
        raise ConfigError("fps", f"must be positive, got {fps}")
    feature_info = _feature_info(features, video_key, width, height, rate, video)
    schema = _data_schema(features)
    out_dir = Path(out_dir)
    for key in extra_info or {}:
        if key in INFO_KEYS:
            raise InputError(out_dir / INFO_PATH, f"extra_info key '{key}' would overwrite a LeRobot key")
    with atomic_dir(out_dir) as root:
        data_files = _RollingParquet(root, schema, data_files_size_in_mb, chunks_size)
        video_files = _VideoFiles(root, video_key, rate, video_files_size_in_mb, chunks_size)
        tasks: dict[str, int] = {}
        rows: list[dict[str, Any]] = []
        episode_stats: dict[str, list[dict[str, np.ndarray]]] = {}
        total_frames = 0
        tmp_video = root / ".episode.mp4"
        try:
            for episode_index, ep in enumerate(progress(episodes, desc="export", unit="episode")):
                where = f"episode {episode_index} ({ep.task!r})"
                n, arrays = _episode_arrays(ep, features, where)
                metadata = _episode_metadata(ep, where, rows[0] if rows else None)
                count, hist = _encode_episode(tmp_video, ep.frames(), rate, width, height, video, where)
                if count == 0:
                    raise ShapeError(f"{where}: frames", "at least one frame", (0,))
                if n is not None and count != n:
                    raise ShapeError(f"{where}: frames", f"{n} frames (the rows of its data arrays)", (count,))
                chunk_v, file_v, from_ts, to_ts = video_files.append(tmp_video, count)
                tmp_video.unlink()
                task_index = tasks.setdefault(ep.task, len(tasks))
                frame_index = np.arange(count, dtype=np.int64)
                defaults = {
                    "timestamp": (frame_index / float(rate)).astype(np.float32),
                    "frame_index": frame_index,
                    "episode_index": np.full(count, episode_index, np.int64),
                    "index": np.arange(total_frames, total_frames + count, dtype=np.int64),
                    "task_index": np.full(count, task_index, np.int64),
                }
                columns = {key: _column(arrays[key], spec) for key, spec in features.items()}
                columns.update({key: pa.array(values) for key, values in defaults.items()})
                chunk_d, file_d = data_files.write(pa.table(columns, schema=schema))

                stats = {video_key: _histogram_stats(hist, count)}
                for key, spec in features.items():
                    if spec.dtype != "string":
                        stats[key] = _vector_stats(np.asarray(arrays[key]).reshape(count, -1))
                for key, values in defaults.items():
                    stats[key] = _vector_stats(values.reshape(count, 1))
                for key, value in stats.items():
                    episode_stats.setdefault(key, []).append(value)

                row: dict[str, Any] = {
                    "episode_index": episode_index, "tasks": [ep.task], "length": count,
                    "data/chunk_index": chunk_d, "data/file_index": file_d,
                    "dataset_from_index": total_frames, "dataset_to_index": total_frames + count,
                    f"videos/{video_key}/chunk_index": chunk_v, f"videos/{video_key}/file_index": file_v,
                    f"videos/{video_key}/from_timestamp": from_ts, f"videos/{video_key}/to_timestamp": to_ts,
                }  # fmt: skip
                row.update(metadata)
                for key, value in stats.items():
                    row.update({f"stats/{key}/{name}": v.tolist() for name, v in value.items()})
                rows.append(row)
                total_frames += count
        finally:
            data_files.close()
            video_files.close()
        data_files.finish()
        _write_episodes(root, rows, video_key, data_files_size_in_mb, chunks_size)
        pq.write_table(_tasks_table(tasks), root / TASKS_PATH, **_PARQUET_OPTIONS)
        if rows:
            aggregated = {key: _stats_lists(_aggregate(values)) for key, values in episode_stats.items()}
            (root / STATS_PATH).write_text(json.dumps(aggregated, indent=4) + "\n")
        info: dict[str, Any] = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": robot_type,
            "total_episodes": len(rows),
            "total_frames": total_frames,
            "total_tasks": len(tasks),
            "chunks_size": chunks_size,
            "data_files_size_in_mb": data_files_size_in_mb,
            "video_files_size_in_mb": video_files_size_in_mb,
            "fps": _fps_value(rate),
            "splits": {"train": f"0:{len(rows)}"} if rows else {},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH,
            "features": feature_info,
        }
        info.update(extra_info or {})
        text = json.dumps(info, indent=4, ensure_ascii=False, default=_json_default)
        (root / INFO_PATH).write_text(text + "\n")
        info = json.loads(text)
    return info


# ---------------------------------------------------------------- a small reader


def _parquet_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("chunk-*/file-*.parquet"))


def read_dataset_summary(root: str | Path) -> dict:
    """What a written dataset holds, read with pyarrow only (for tests and logs).

    Keys: total_episodes, total_frames, fps, features (sorted names), tasks (by task_index),
    episode_lengths (by episode_index), data_rows (rows over all data files), data_files,
    video_files ({video key: file count}).
    """
    root = Path(root)
    info_path = root / INFO_PATH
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
    tasks = pq.read_table(root / TASKS_PATH).to_pydict()
    by_index = sorted(zip(tasks["task_index"], tasks["__index_level_0__"], strict=True))
    videos = {key: len(list((root / "videos" / key).glob("chunk-*/file-*.mp4")))
              for key, ft in info["features"].items() if ft["dtype"] == "video"}  # fmt: skip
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

