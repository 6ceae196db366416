"""Writing a LeRobot v3.0 dataset (:func:`write_dataset`; the layout in
:mod:`ego2robot.export.lerobot.layout`), on pyarrow and PyAV, into a temporary folder renamed
into place when complete."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ego2robot.errors import ConfigError, InputError, ShapeError
from ego2robot.export.lerobot.layout import (
    CODEBASE_VERSION,
    DATA_PATH,
    ENCODERS,
    INFO_KEYS,
    INFO_PATH,
    STATS_PATH,
    TASKS_PATH,
    VIDEO_PATH,
    ExportEpisode,
    FeatureSpec,
    VideoSettings,
    check_features,
    feature_info,
    fps_value,
)
from ego2robot.export.lerobot.stats import aggregate, histogram_stats, stats_lists, vector_stats
from ego2robot.export.lerobot.tables import (
    PARQUET_OPTIONS,
    RollingParquet,
    column,
    data_schema,
    episode_arrays,
    episode_metadata,
    tasks_table,
    write_episodes,
)
from ego2robot.export.lerobot.video import VideoFiles, encode_episode
from ego2robot.io.atomic import atomic_dir
from ego2robot.io.video import fps_fraction
from ego2robot.progress import progress


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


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
    chunks_size: int,
    data_files_size_in_mb: float,
    video_files_size_in_mb: float,
    robot_type: str | None = None,
    extra_info: dict | None = None,
) -> dict:
    """Write a LeRobot v3.0 dataset to ``out_dir`` (layout in the module docstring); return info.json.

    One video feature ``video_key`` of ``width`` × ``height`` frames plus the per-frame
    ``features``. ``video``, ``chunks_size`` and the file-size targets are the ``export``
    knobs (LeRobot's defaults as shipped; no second default here). The dataset is built in
    a temporary folder beside ``out_dir`` and renamed into place when complete (an existing
    ``out_dir`` is replaced whole). ``extra_info`` keys are added at the top level of
    info.json; they must not shadow its own keys.

    Raises :class:`ShapeError` when a data array or frame disagrees with its FeatureSpec, the
    frame size or the episode's frame count; :class:`InputError` for missing or undeclared
    data keys, reserved metadata keys; :class:`ConfigError` for bad features or settings.
    """
    check_features(features, video_key)
    if video.codec not in ENCODERS:
        raise ConfigError("video.codec", f"{video.codec!r} is not one of {sorted(ENCODERS)}")
    if width < 1 or height < 1 or (video.pix_fmt.startswith("yuv420") and (width % 2 or height % 2)):
        raise ShapeError("video frame size", f"positive (height, width), even for {video.pix_fmt}", (height, width))
    if chunks_size < 1 or data_files_size_in_mb <= 0 or video_files_size_in_mb <= 0:
        raise ConfigError("chunks_size / *_files_size_in_mb", "must be positive")
    rate = fps_fraction(fps)
    if rate <= 0:
        raise ConfigError("fps", f"must be positive, got {fps}")
    info_features = feature_info(features, video_key, width, height, rate, video)
    schema = data_schema(features)
    out_dir = Path(out_dir)
    for key in extra_info or {}:
        if key in INFO_KEYS:
            raise InputError(out_dir / INFO_PATH, f"extra_info key '{key}' would overwrite a LeRobot key")
    with atomic_dir(out_dir) as root:
        data_files = RollingParquet(root, schema, data_files_size_in_mb, chunks_size)
        video_files = VideoFiles(root, video_key, rate, video_files_size_in_mb, chunks_size)
        tasks: dict[str, int] = {}
        rows: list[dict[str, Any]] = []
        episode_stats: dict[str, list[dict[str, np.ndarray]]] = {}
        total_frames = 0
        tmp_video = root / ".episode.mp4"
        try:
            for episode_index, ep in enumerate(progress(episodes, desc="export", unit="episode")):
                where = f"episode {episode_index} ({ep.task!r})"
                n, arrays = episode_arrays(ep, features, where)
                metadata = episode_metadata(ep, where, rows[0] if rows else None)
                count, hist = encode_episode(tmp_video, ep.frames(), rate, width, height, video, where)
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
                columns = {key: column(arrays[key], spec) for key, spec in features.items()}
                columns.update({key: pa.array(values) for key, values in defaults.items()})
                chunk_d, file_d = data_files.write(pa.table(columns, schema=schema))

                stats = {video_key: histogram_stats(hist, count)}
                for key, spec in features.items():
                    if spec.dtype != "string":
                        stats[key] = vector_stats(np.asarray(arrays[key]).reshape(count, -1))
                for key, values in defaults.items():
                    stats[key] = vector_stats(values.reshape(count, 1))
                for key, value in stats.items():
                    episode_stats.setdefault(key, []).append(value)

                row: dict[str, Any] = {
                    "episode_index": episode_index,
                    "tasks": [ep.task],
                    "length": count,
                    "data/chunk_index": chunk_d,
                    "data/file_index": file_d,
                    "dataset_from_index": total_frames,
                    "dataset_to_index": total_frames + count,
                    f"videos/{video_key}/chunk_index": chunk_v,
                    f"videos/{video_key}/file_index": file_v,
                    f"videos/{video_key}/from_timestamp": from_ts,
                    f"videos/{video_key}/to_timestamp": to_ts,
                }
                row.update(metadata)
                for key, value in stats.items():
                    row.update({f"stats/{key}/{name}": v.tolist() for name, v in value.items()})
                rows.append(row)
                total_frames += count
        finally:
            data_files.close()
            video_files.close()
        data_files.finish()
        write_episodes(root, rows, video_key, data_files_size_in_mb, chunks_size)
        pq.write_table(tasks_table(tasks), root / TASKS_PATH, **PARQUET_OPTIONS)
        if rows:
            aggregated = {key: stats_lists(aggregate(values)) for key, values in episode_stats.items()}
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
            "fps": fps_value(rate),
            "splits": {"train": f"0:{len(rows)}"} if rows else {},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH,
            "features": info_features,
        }
        info.update(extra_info or {})
        text = json.dumps(info, indent=4, ensure_ascii=False, default=_json_default)
        (root / INFO_PATH).write_text(text + "\n")
        info = json.loads(text)
    return info
