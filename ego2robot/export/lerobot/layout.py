"""The LeRobot dataset format v3.0 (the layout lerobot 0.4.4 loads): paths, features, settings.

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

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import pyarrow as pa

from ego2robot.errors import ConfigError, ShapeError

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
INFO_KEYS = (
    "codebase_version",
    "robot_type",
    "total_episodes",
    "total_frames",
    "total_tasks",
    "chunks_size",
    "data_files_size_in_mb",
    "video_files_size_in_mb",
    "fps",
    "splits",
    "data_path",
    "video_path",
    "features",
)

ARROW_TYPES = {
    "float32": pa.float32(),
    "float64": pa.float64(),
    "int64": pa.int64(),
    "bool": pa.bool_(),
    "string": pa.string(),
}
#: VideoSettings.codec -> (PyAV encoder, the codec name lerobot's get_video_info records)
ENCODERS = {"av1": ("libsvtav1", "av1"), "h264": ("libx264", "h264")}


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

    ``codec``, ``pix_fmt`` and ``crf`` are the ``export`` knobs (no defaults here:
    ``ExportSettings.video()`` in :mod:`ego2robot.export.stage`). ``gop`` is the keyframe
    interval (lerobot uses 2, so a random frame costs at most one extra decode); ``preset``
    is the encoder's (libsvtav1: a number, default 12 as lerobot; libx264: a name, default
    the encoder's own): LeRobot's, not knobs.
    """

    codec: str
    pix_fmt: str
    crf: int
    gop: int = 2
    preset: str | None = None


def check_features(features: dict[str, FeatureSpec], video_key: str) -> None:
    for key in [*features, video_key]:
        if "/" in key:
            raise ConfigError(f"features.{key}", "a LeRobot feature name must not contain '/'")
        if key in DEFAULT_FEATURES:
            raise ConfigError(f"features.{key}", "is one of lerobot's default features, written by the writer")
    if video_key in features:
        raise ConfigError(f"features.{video_key}", "is the video key; it must not be a data feature too")
    for key, spec in features.items():
        if spec.dtype not in ARROW_TYPES:
            raise ConfigError(f"features.{key}.dtype", f"{spec.dtype!r} is not one of {sorted(ARROW_TYPES)}")
        shape = tuple(spec.shape)
        if len(shape) != 1 or shape[0] < 1:
            raise ShapeError(f"features.{key}.shape", "(k,) with k >= 1", shape)
        if spec.dtype == "string" and shape != (1,):
            raise ShapeError(f"features.{key}.shape", "(1,) for a string feature", shape)
        if spec.names is not None and len(spec.names) != shape[0]:
            raise ShapeError(f"features.{key}.names", f"({shape[0]},) names", (len(spec.names),))


def advance(chunk_index: int, file_index: int, chunks_size: int) -> tuple[int, int]:
    """lerobot's update_chunk_file_indices."""
    return (chunk_index + 1, 0) if file_index == chunks_size - 1 else (chunk_index, file_index + 1)


def fps_value(rate: Fraction) -> int | float:
    return int(rate) if rate.denominator == 1 else float(rate)


def feature_info(
    features: dict[str, FeatureSpec], video_key: str, width: int, height: int, rate: Fraction, video: VideoSettings
) -> dict[str, Any]:
    video_info = {
        "video.height": height,
        "video.width": width,
        "video.codec": ENCODERS[video.codec][1],
        "video.pix_fmt": video.pix_fmt,
        "video.is_depth_map": False,
        "video.fps": fps_value(rate),
        "video.channels": 3,
        "has_audio": False,
    }
    out: dict[str, Any] = {
        video_key: {
            "dtype": "video",
            "shape": [height, width, 3],
            "names": ["height", "width", "channels"],
            "info": video_info,
        },
    }
    for key, spec in features.items():
        out[key] = {
            "dtype": spec.dtype,
            "shape": list(spec.shape),
            "names": list(spec.names) if spec.names is not None else None,
        }
    out.update({key: dict(ft) for key, ft in DEFAULT_FEATURES.items()})
    return out
