"""The dataset's Parquet tables: the per-frame data files (columns checked against the
features, rolling by size like lerobot), the episodes table and the tasks table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ego2robot.errors import InputError, ShapeError
from ego2robot.export.lerobot.layout import (
    ARROW_TYPES,
    DATA_PATH,
    DEFAULT_FEATURES,
    EPISODES_PATH,
    ExportEpisode,
    FeatureSpec,
    advance,
)

EPISODE_COLUMNS = ("episode_index", "tasks", "length", "dataset_from_index", "dataset_to_index")
PARQUET_OPTIONS = {"compression": "snappy", "use_dictionary": True}


def _arrow_type(spec: FeatureSpec) -> pa.DataType:
    base = ARROW_TYPES[spec.dtype]
    return base if tuple(spec.shape) == (1,) else pa.list_(base, spec.shape[0])


def data_schema(features: dict[str, FeatureSpec]) -> pa.Schema:
    fields = [pa.field(key, _arrow_type(spec)) for key, spec in features.items()]
    fields += [pa.field(key, ARROW_TYPES[ft["dtype"]]) for key, ft in DEFAULT_FEATURES.items()]
    return pa.schema(fields)


def episode_arrays(ep: ExportEpisode, features: dict[str, FeatureSpec], where: str) -> tuple[int | None, dict]:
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


def episode_metadata(ep: ExportEpisode, where: str, first_row: dict[str, Any] | None) -> dict[str, Any]:
    """The episode's metadata columns, checked: scalars, no writer column, episode 0's keys."""
    out = {}
    for key, value in ep.metadata.items():
        if key in EPISODE_COLUMNS or "/" in key:  # the writer's own columns are the ones with a '/'
            raise InputError(where, f"metadata key '{key}' is a column name the writer uses or holds '/'")
        if isinstance(value, np.generic):
            value = value.item()
        if value is not None and not isinstance(value, str | int | float | bool):
            raise InputError(where, f"metadata['{key}'] is a {type(value).__name__}, not a scalar")
        out[key] = value
    if first_row is not None:
        expected = sorted(k for k in first_row if k not in EPISODE_COLUMNS and "/" not in k)
        if sorted(out) != expected:
            raise InputError(where, f"metadata keys {sorted(out)} differ from episode 0's {expected}")
    return out


def column(values: Any, spec: FeatureSpec) -> pa.Array:
    if spec.dtype == "string":
        return pa.array(values, pa.string())
    if tuple(spec.shape) == (1,):
        return pa.array(values, ARROW_TYPES[spec.dtype])
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), ARROW_TYPES[spec.dtype])
    return pa.FixedSizeListArray.from_arrays(flat, spec.shape[0])


def _write_empty(path: Path, schema: pa.Schema) -> None:
    """A Parquet file with ``schema`` and no row group (``datasets`` fails on a 0-row row group)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.ParquetWriter(path, schema, **PARQUET_OPTIONS).close()


class RollingParquet:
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
                self.chunk_index, self.file_index = advance(self.chunk_index, self.file_index, self.chunks_size)
        if self.writer is None:
            self.path = self._path()
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(self.path, self.schema, **PARQUET_OPTIONS)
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


def tasks_table(tasks: dict[str, int]) -> pa.Table:
    """meta/tasks.parquet as pandas writes ``DataFrame({"task_index": ...}, index=tasks)``."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": "__index_level_0__",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    schema = pa.schema(
        [pa.field("task_index", pa.int64()), pa.field("__index_level_0__", pa.string())],
        metadata={b"pandas": json.dumps(pandas_meta).encode()},
    )
    return pa.table({"task_index": list(tasks.values()), "__index_level_0__": list(tasks)}, schema=schema)


def write_episodes(root: Path, rows: list[dict[str, Any]], video_key: str, limit_mb: float, chunks_size: int) -> None:
    """meta/episodes/chunk-CCC/file-FFF.parquet, split so a file stays under ``limit_mb``."""
    base = [
        pa.field("episode_index", pa.int64()),
        pa.field("tasks", pa.list_(pa.string())),
        pa.field("length", pa.int64()),
        pa.field("data/chunk_index", pa.int64()),
        pa.field("data/file_index", pa.int64()),
        pa.field("dataset_from_index", pa.int64()),
        pa.field("dataset_to_index", pa.int64()),
        pa.field(f"videos/{video_key}/chunk_index", pa.int64()),
        pa.field(f"videos/{video_key}/file_index", pa.int64()),
        pa.field(f"videos/{video_key}/from_timestamp", pa.float64()),
        pa.field(f"videos/{video_key}/to_timestamp", pa.float64()),
    ]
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
        pq.write_table(piece, path, **PARQUET_OPTIONS)
        chunk_index, file_index = advance(chunk_index, file_index, chunks_size)
