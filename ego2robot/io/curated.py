"""Reading what curation wrote, for the export: the curated-frame table and the L3 audit records.

- ``data/curate/{source}/{morphology}/frames.parquet`` (:data:`CURATED_FRAMES_SCHEMA`): one
  row per frame of every episode, ``valid`` true for the frames that go out; written by
  :func:`ego2robot.curation.stage.run_curation`, read by :func:`read_curated`.
- ``data/curate/{source}/{morphology}/l3/{episode}.json``: an L3 audit record (``status``
  ``consistent`` / ``inconsistent`` / ``unaudited``, ``why``, ...), written by
  :mod:`ego2robot.curation.l3`, read by :func:`read_audit` (``unaudited`` when there is none).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ego2robot.errors import InputError
from ego2robot.io import tables

UNAUDITED = "unaudited"  # the L3 status of an episode no VLM judged (ego2robot.curation.l3)

CURATED_FRAMES_SCHEMA = pa.schema(
    [
        pa.field("episode", pa.string(), nullable=False),
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("valid", pa.bool_(), nullable=False),
        pa.field("reasons", pa.list_(pa.string()), nullable=False),
    ]
)


def read_audit(audit_file: str | Path | None) -> dict[str, Any]:
    """An L3 audit record (``unaudited`` when there is none)."""
    if audit_file is None:
        return {"status": UNAUDITED, "why": "no audit"}
    try:
        record = json.loads(Path(audit_file).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(audit_file, f"not a readable audit record ({exc})") from None
    if not isinstance(record, dict) or "status" not in record:
        raise InputError(audit_file, "not an audit record (no status)")
    return record


def read_curated(out_dir: str | Path) -> dict[str, np.ndarray]:
    """Per episode, the (T,) curated-frame mask written by
    :func:`ego2robot.curation.stage.run_curation`."""
    table = tables.read_table(Path(out_dir) / "frames.parquet", CURATED_FRAMES_SCHEMA)
    episodes = table.column("episode").to_pylist()
    valid = table.column("valid").to_numpy(zero_copy_only=False)
    out: dict[str, list[bool]] = {}
    for name, v in zip(episodes, valid):
        out.setdefault(name, []).append(bool(v))
    return {k: np.asarray(v, bool) for k, v in out.items()}
