"""Per-frame Parquet tables of the episode contract (schemas in ``docs/data-format.md``).

Fixed-size lists keep one row per frame (camera) or per frame and hand (hands) while the
arrays stay dense: ``T_world_cam`` is 16 doubles (4×4 row-major), ``keypoints`` 21 × 3
doubles in the camera frame (metres, OpenCV axes), ``keypoint_confidence`` 21 floats.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ego2robot.errors import InputError, ShapeError
from ego2robot.io.atomic import atomic_file

NUM_KEYPOINTS = 21
HANDS = ("left", "right")
_NUMPY_TYPES = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float32(): np.float32, pa.float64(): np.float64}


def arrow_array(values: Any, type: pa.DataType) -> pa.Array:
    """``pa.array(values, type)`` for a numpy array (flattened) or a sequence of strings,
    built from buffers. ``pa.array`` asks pyarrow's pandas shim whether its input is a
    pandas object, which imports pandas: about 1 s in every job process, most of which only
    read and write a few tables. Numeric types: int32, int64, float32, float64, bool."""
    if pa.types.is_string(type):
        encoded = [str(v).encode("utf-8") for v in values]
        offsets = np.zeros(len(encoded) + 1, np.int32)
        np.cumsum([len(e) for e in encoded], out=offsets[1:])
        return pa.StringArray.from_buffers(len(encoded), pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded)))
    flat = np.asarray(values).reshape(-1)
    if pa.types.is_boolean(type):
        bits = np.packbits(flat.astype(bool), bitorder="little")
        return pa.Array.from_buffers(type, len(flat), [None, pa.py_buffer(bits)])
    if type not in _NUMPY_TYPES:
        raise TypeError(f"arrow_array: no buffer layout for {type}")
    data = np.ascontiguousarray(flat, dtype=_NUMPY_TYPES[type])
    return pa.Array.from_buffers(type, len(data), [None, pa.py_buffer(data)])


CAMERA_SCHEMA = pa.schema(
    [
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("timestamp", pa.float64(), nullable=False),
        pa.field("T_world_cam", pa.list_(pa.float64(), 16), nullable=False),
    ]
)

HANDS_SCHEMA = pa.schema(
    [
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("hand", pa.string(), nullable=False),
        pa.field("keypoints", pa.list_(pa.list_(pa.float64(), 3), NUM_KEYPOINTS), nullable=False),
        pa.field("keypoint_confidence", pa.list_(pa.float32(), NUM_KEYPOINTS), nullable=False),
        pa.field("confidence", pa.float32(), nullable=False),
        pa.field("valid", pa.bool_(), nullable=False),
    ]
)


def write_table(path: str | Path, table: pa.Table) -> None:
    """Write a Parquet table atomically (zstd-compressed)."""
    with atomic_file(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def read_table(path: str | Path, schema: pa.Schema) -> pa.Table:
    """Read a Parquet table and check it carries ``schema``'s columns with their types."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "table not found")
    try:  # ParquetFile, not pq.read_table, which goes through pyarrow.dataset and imports pandas
        with pq.ParquetFile(path) as parquet:
            table = parquet.read()
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(path, f"not a readable Parquet file ({exc})") from exc
    for field in schema:
        if field.name not in table.column_names:
            raise InputError(path, f"missing column '{field.name}'")
        if not table.schema.field(field.name).type.equals(field.type):
            raise InputError(
                path,
                f"column '{field.name}' has type {table.schema.field(field.name).type}, expected {field.type}",
            )
    return table.select(schema.names)


def numpy_of(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A column of one of the numeric types :func:`arrow_array` builds (no nulls: every
    schema here is non-nullable) as a numpy array, read from its buffers. (``to_numpy``
    and ``np.asarray`` go through pyarrow's pandas shim, which imports pandas.)"""
    values = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if values.null_count:
        raise ValueError(f"numpy_of: {values.null_count} nulls in a {values.type} column")
    data = values.buffers()[1]
    if pa.types.is_boolean(values.type):
        bits = np.frombuffer(data, np.uint8) if data is not None else np.zeros(0, np.uint8)
        return np.unpackbits(bits, bitorder="little", count=values.offset + len(values))[values.offset :].astype(bool)
    dtype = np.dtype(_NUMPY_TYPES[values.type])
    if data is None:
        return np.zeros(0, dtype)
    return np.frombuffer(data, dtype, count=len(values), offset=values.offset * dtype.itemsize).copy()


def _rows_of(table: pa.Table, hand: str) -> pa.Table:
    """The rows of ``table`` whose ``hand`` column is ``hand`` (a numpy mask: comparing with
    a Python string through ``pyarrow.compute`` converts it via the pandas shim)."""
    mask = np.array([h == hand for h in table.column("hand").to_pylist()], bool)
    return table.filter(arrow_array(mask, pa.bool_()))


def _fixed_list_to_numpy(column: pa.ChunkedArray, shape: tuple[int, ...]) -> np.ndarray:
    values = column.combine_chunks()
    while pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    return numpy_of(values).reshape((-1, *shape))


def camera_table(T_world_cam: np.ndarray, fps: float) -> pa.Table:
    """Build ``camera.parquet`` from (T, 4, 4) camera-to-world poses."""
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    if T_world_cam.ndim != 3 or T_world_cam.shape[1:] != (4, 4):
        raise ShapeError("T_world_cam", "(T, 4, 4)", T_world_cam.shape)
    n = len(T_world_cam)
    return pa.table(
        {
            "frame": arrow_array(np.arange(n), pa.int32()),
            "timestamp": arrow_array(np.arange(n) / fps, pa.float64()),
            "T_world_cam": pa.FixedSizeListArray.from_arrays(arrow_array(T_world_cam, pa.float64()), 16),
        },
        schema=CAMERA_SCHEMA,
    )


def camera_poses(table: pa.Table) -> np.ndarray:
    """(T, 4, 4) camera-to-world poses from a ``camera.parquet`` table, ordered by frame."""
    order = np.argsort(numpy_of(table.column("frame")))
    return _fixed_list_to_numpy(table.column("T_world_cam"), (4, 4))[order]


def hands_table(
    keypoints_cam: dict[str, np.ndarray],
    valid: dict[str, np.ndarray],
    confidence: dict[str, np.ndarray] | None = None,
    keypoint_confidence: dict[str, np.ndarray] | None = None,
) -> pa.Table:
    """Build ``hands.parquet``: one row per frame and hand present.

    ``keypoints_cam[hand]`` is (T, 21, 3) in the camera frame; ``valid[hand]`` is (T,) bool.
    Confidences default to 1 where valid and 0 elsewhere.
    """
    columns: dict[str, list] = {name: [] for name in HANDS_SCHEMA.names}
    for hand in HANDS:
        if hand not in keypoints_cam:
            continue
        kp = np.asarray(keypoints_cam[hand], dtype=np.float64)
        if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3):
            raise ShapeError(f"keypoints_cam[{hand}]", "(T, 21, 3)", kp.shape)
        n = len(kp)
        ok = np.asarray(valid[hand], dtype=bool)
        if ok.shape != (n,):
            raise ShapeError(f"valid[{hand}]", f"({n},)", ok.shape)
        conf = np.asarray(confidence[hand], dtype=np.float32) if confidence is not None else ok.astype(np.float32)
        kp_conf = (
            np.asarray(keypoint_confidence[hand], dtype=np.float32)
            if keypoint_confidence is not None
            else np.repeat(conf[:, None], NUM_KEYPOINTS, axis=1)
        )
        columns["frame"].append(np.arange(n, dtype=np.int32))
        columns["hand"].append(np.full(n, hand))
        columns["keypoints"].append(kp.reshape(n, -1))
        columns["keypoint_confidence"].append(kp_conf)
        columns["confidence"].append(conf)
        columns["valid"].append(ok)
    if not columns["frame"]:
        return HANDS_SCHEMA.empty_table()
    kp_flat = np.concatenate(columns["keypoints"]).reshape(-1)
    return pa.table(
        {
            "frame": arrow_array(np.concatenate(columns["frame"]), pa.int32()),
            "hand": arrow_array(np.concatenate(columns["hand"]).tolist(), pa.string()),
            "keypoints": pa.FixedSizeListArray.from_arrays(
                pa.FixedSizeListArray.from_arrays(arrow_array(kp_flat, pa.float64()), 3), NUM_KEYPOINTS
            ),
            "keypoint_confidence": pa.FixedSizeListArray.from_arrays(
                arrow_array(np.concatenate(columns["keypoint_confidence"]), pa.float32()),
                NUM_KEYPOINTS,
            ),
            "confidence": arrow_array(np.concatenate(columns["confidence"]), pa.float32()),
            "valid": arrow_array(np.concatenate(columns["valid"]), pa.bool_()),
        },
        schema=HANDS_SCHEMA,
    )


def hand_arrays(table: pa.Table, hand: str, num_frames: int) -> dict[str, np.ndarray]:
    """Dense per-frame arrays of one hand: keypoints (T,21,3), confidences, valid (T,).

    Frames without a row for that hand come back invalid with NaN keypoints.
    """
    rows = _rows_of(table, hand)
    keypoints = np.full((num_frames, NUM_KEYPOINTS, 3), np.nan)
    kp_conf = np.zeros((num_frames, NUM_KEYPOINTS), dtype=np.float32)
    conf = np.zeros(num_frames, dtype=np.float32)
    valid = np.zeros(num_frames, dtype=bool)
    if rows.num_rows:
        frames = numpy_of(rows.column("frame"))
        inside = (frames >= 0) & (frames < num_frames)
        frames = frames[inside]
        keypoints[frames] = _fixed_list_to_numpy(rows.column("keypoints"), (NUM_KEYPOINTS, 3))[inside]
        kp_conf[frames] = _fixed_list_to_numpy(rows.column("keypoint_confidence"), (NUM_KEYPOINTS,))[inside]
        conf[frames] = numpy_of(rows.column("confidence"))[inside]
        valid[frames] = numpy_of(rows.column("valid"))[inside]
    return {
        "keypoints": keypoints,
        "keypoint_confidence": kp_conf,
        "confidence": conf,
        "valid": valid,
    }


GRIPPER_SCHEMA = pa.schema(
    [
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("hand", pa.string(), nullable=False),
        pa.field("position", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("quat", pa.list_(pa.float64(), 4), nullable=False),
        pa.field("width", pa.float64(), nullable=False),
        pa.field("position_cam", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("quat_cam", pa.list_(pa.float64(), 4), nullable=False),
        pa.field("valid", pa.bool_(), nullable=False),
        pa.field("detected", pa.bool_(), nullable=False),
        pa.field("gap", pa.string(), nullable=False),
        pa.field("orientation_frozen", pa.bool_(), nullable=False),
        pa.field("velocity_filtered", pa.bool_(), nullable=False),
    ]
)


def _fixed(values: np.ndarray, size: int) -> pa.FixedSizeListArray:
    return pa.FixedSizeListArray.from_arrays(arrow_array(values, pa.float64()), size)


def gripper_table(trajectories: list) -> pa.Table:
    """Build ``gripper.parquet`` from :class:`~ego2robot.action.trajectory.HandTrajectory`s."""
    if not trajectories:
        return GRIPPER_SCHEMA.empty_table()
    parts = []
    for tr in trajectories:
        n = len(tr.position)
        parts.append(
            pa.table(
                {
                    "frame": arrow_array(np.arange(n), pa.int32()),
                    "hand": arrow_array([tr.side] * n, pa.string()),
                    "position": _fixed(tr.position, 3),
                    "quat": _fixed(tr.quat, 4),
                    "width": arrow_array(tr.width, pa.float64()),
                    "position_cam": _fixed(tr.position_cam, 3),
                    "quat_cam": _fixed(tr.quat_cam, 4),
                    "valid": arrow_array(tr.valid, pa.bool_()),
                    "detected": arrow_array(tr.detected, pa.bool_()),
                    "gap": arrow_array([str(g) for g in tr.gap], pa.string()),
                    "orientation_frozen": arrow_array(tr.frozen, pa.bool_()),
                    "velocity_filtered": arrow_array(tr.filtered, pa.bool_()),
                },
                schema=GRIPPER_SCHEMA,
            )
        )
    return pa.concat_tables(parts)


def gripper_arrays(table: pa.Table, hand: str) -> dict[str, np.ndarray]:
    """Per-frame arrays of one hand from ``gripper.parquet`` (ordered by frame)."""
    rows = _rows_of(table, hand)
    rows = rows.take(pc.sort_indices(rows.column("frame")))
    out = {
        "frame": numpy_of(rows.column("frame")),
        "position": _fixed_list_to_numpy(rows.column("position"), (3,)),
        "quat": _fixed_list_to_numpy(rows.column("quat"), (4,)),
        "position_cam": _fixed_list_to_numpy(rows.column("position_cam"), (3,)),
        "quat_cam": _fixed_list_to_numpy(rows.column("quat_cam"), (4,)),
        "gap": np.asarray(rows.column("gap").to_pylist(), dtype=object),
    }
    for name in ("width", "valid", "detected", "orientation_frozen", "velocity_filtered"):
        out[name] = numpy_of(rows.column(name))
    return out


RENDER_FRAMES_SCHEMA = pa.schema(
    [
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("detected_left", pa.bool_(), nullable=False),
        pa.field("detected_right", pa.bool_(), nullable=False),
        pa.field("tracking_error_left_m", pa.float64(), nullable=False),
        pa.field("tracking_error_right_m", pa.float64(), nullable=False),
        pa.field("home_blend", pa.bool_(), nullable=False),
        pa.field("robot_pixels", pa.int64(), nullable=False),
        pa.field("gripper_pixels", pa.int64(), nullable=False),
        pa.field("visible_pixels", pa.int64(), nullable=False),
        pa.field("robot_mask_fraction", pa.float64(), nullable=False),
        pa.field("self_contacts", pa.int64(), nullable=False),
        pa.field("cross_arm_contacts", pa.int64(), nullable=False),
        pa.field("person_fraction", pa.float64(), nullable=False),
        pa.field("interpolated_left", pa.bool_(), nullable=False),
        pa.field("interpolated_right", pa.bool_(), nullable=False),
    ]
)
# Columns a frames.parquet of an older render stage lacks: read_render_frames leaves them out.
RENDER_FRAMES_LATER = ("person_fraction", "interpolated_left", "interpolated_right")


def render_frames_table(facts, sides: list[str]) -> pa.Table:
    """``frames.parquet`` of the render stage: one row per frame with the L1 facts.

    Per-hand columns exist for both hands; a hand the episode does not have reads
    not detected with NaN error.
    """
    n = len(facts.robot_pixels)
    columns: dict[str, Any] = {"frame": np.arange(n, dtype=np.int32)}
    for side in HANDS:
        k = sides.index(side) if side in sides else None
        columns[f"detected_{side}"] = facts.detected[:, k] if k is not None else np.zeros(n, bool)
        columns[f"tracking_error_{side}_m"] = facts.tracking_error[:, k] if k is not None else np.full(n, np.nan)
        columns[f"interpolated_{side}"] = facts.interpolated[:, k] if k is not None else np.zeros(n, bool)
    columns.update(
        home_blend=facts.home_blend,
        robot_pixels=facts.robot_pixels,
        gripper_pixels=facts.gripper_pixels,
        visible_pixels=facts.visible_pixels,
        robot_mask_fraction=facts.mask_fraction,
        self_contacts=facts.self_contacts,
        cross_arm_contacts=facts.cross_arm_contacts,
        person_fraction=facts.person_fraction,
    )
    return pa.table(
        {f.name: arrow_array(columns[f.name], f.type) for f in RENDER_FRAMES_SCHEMA}, schema=RENDER_FRAMES_SCHEMA
    )


def read_render_frames(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a render stage's ``frames.parquet`` as arrays. A file written before a
    column of ``RENDER_FRAMES_LATER`` existed still reads, without that column (a reader
    that needs it says so)."""
    try:
        with pq.ParquetFile(path) as parquet:
            present = set(parquet.schema_arrow.names)
    except (pa.ArrowInvalid, OSError):
        present = set()  # read_table names what is wrong with the file
    fields = [f for f in RENDER_FRAMES_SCHEMA if f.name not in RENDER_FRAMES_LATER or f.name in present]
    table = read_table(path, pa.schema(fields))
    return {name: numpy_of(table.column(name)) for name in table.column_names}
