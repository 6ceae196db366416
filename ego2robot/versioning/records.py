"""Snakemake's job records, carried inside the DVC-tracked stage folders.

Snakemake decides what to rerun from file modification times plus one record per output
file under ``.snakemake/metadata/`` (the params, code and input checksums of the job that
wrote it). DVC versions the files but not those records, and restores files with new,
arbitrarily ordered mtimes. In a fresh clone after ``dvc pull``, or in the temporary
workspace of a queued ``dvc exp run``, Snakemake would then rerun jobs whose inputs merely
look newer, and could not see a changed threshold at all (no record, no params trigger).

So each DVC stage, after its Snakemake run, exports the records of the outputs in its
folder to ``<folder>/.snakemake-records.json`` (:func:`export_records`; DVC tracks it with
the data). When the workflow starts (``common.smk``), :func:`import_records` writes back
every record whose output exists but whose ``.snakemake/metadata`` entry is missing, and
gives those outputs one common mtime, "now": no restored input is then newer than a
restored output, while outputs stay newer than the scripts and code a clone just wrote.
Outputs that already have a record (an ordinary working tree) are left alone.

The record files' layout is Snakemake's own (``FilePersistence``): the urlsafe-base64 of
the output path, cut into components of at most ``NAME_MAX - 1`` characters, all but the
last prefixed with ``@``. Record contents are copied verbatim.
"""

from __future__ import annotations

import base64
import json
import os
import time
from pathlib import Path
from typing import Any

from ego2robot.io.atomic import write_text_atomic

RECORDS_FILE = ".snakemake-records.json"
METADATA_DIR = Path(".snakemake") / "metadata"
# Imported files of a stage, by the records file's (size, mtime): an unchanged records file
# is not walked again on every start.
IMPORTED_DIR = Path(".snakemake") / "ego2robot-imported"


def encode_key(path: str, name_max: int = 255) -> Path:
    """The record file (relative to the metadata folder) of output ``path``."""
    b64 = base64.urlsafe_b64encode(path.encode()).decode()
    step = name_max - 1
    parts = [b64[i : i + step] for i in range(0, len(b64), step)]
    return Path(*["@" + p for p in parts[:-1]], parts[-1])


def decode_key(relative: Path) -> str:
    """Inverse of :func:`encode_key`: the output path a record file belongs to."""
    return base64.urlsafe_b64decode("".join(p.lstrip("@") for p in relative.parts)).decode()


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX") or 255
    except (OSError, ValueError):
        return 255


def collect_records(stage_dir: str | Path, root: str | Path = ".") -> dict[str, Any]:
    """``{output path: record}`` for the outputs under ``stage_dir`` that Snakemake recorded."""
    root = Path(root)
    metadata = root / METADATA_DIR
    prefix = Path(stage_dir).as_posix().rstrip("/") + "/"
    out: dict[str, Any] = {}
    for dirpath, _, names in os.walk(metadata):
        for name in names:
            file = Path(dirpath) / name
            try:
                output = decode_key(file.relative_to(metadata))
            except (ValueError, UnicodeDecodeError):
                continue  # not a record of Snakemake's layout
            if not output.startswith(prefix):
                continue
            try:
                record = json.loads(file.read_text())
            except (OSError, json.JSONDecodeError):
                continue  # being written by a running Snakemake; it ignores such records too
            if record and not record.get("incomplete") and (root / output).exists():
                out[output] = record
    return dict(sorted(out.items()))


def export_records(stage_dir: str | Path, root: str | Path = ".") -> int:
    """Write ``<stage_dir>/.snakemake-records.json``; the number of records."""
    records = collect_records(stage_dir, root)
    target = Path(root) / stage_dir / RECORDS_FILE
    write_text_atomic(target, json.dumps(records, indent=0, sort_keys=True) + "\n")
    _remember(Path(root), stage_dir, target)
    return len(records)


def _stamp(file: Path) -> str:
    st = file.stat()
    return f"{st.st_size}:{st.st_mtime_ns}"


def _marker(root: Path, stage_dir: str | Path) -> Path:
    return root / IMPORTED_DIR / (Path(stage_dir).as_posix().replace("/", "__") + ".stamp")


def _remember(root: Path, stage_dir: str | Path, records_file: Path) -> None:
    marker = _marker(root, stage_dir)
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text(_stamp(records_file))


def import_records(stage_dirs: list[str], root: str | Path = ".", now: float | None = None) -> int:
    """Restore the missing records of the outputs under ``stage_dirs``; the number restored.

    Each restored output (for a directory output, its ``.snakemake_timestamp``) gets the
    same mtime ``now``: restored inputs are then never newer than restored outputs."""
    root = Path(root)
    metadata = root / METADATA_DIR
    now = time.time() if now is None else now
    restored: list[Path] = []
    for stage_dir in stage_dirs:
        records_file = root / stage_dir / RECORDS_FILE
        if not records_file.is_file():
            continue
        marker = _marker(root, stage_dir)
        if marker.is_file() and marker.read_text() == _stamp(records_file):
            continue
        try:
            records = json.loads(records_file.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # unreadable: Snakemake falls back to its own rules
        metadata.mkdir(parents=True, exist_ok=True)
        name_max = _name_max(metadata)
        for output, record in records.items():
            target = metadata / encode_key(output, name_max)
            if target.exists() or not (root / output).exists():
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(json.dumps(record))
            restored.append(root / output)
        _remember(root, stage_dir, records_file)
    for output in restored:
        carrier = output / ".snakemake_timestamp" if output.is_dir() else output
        if output.is_dir() and not carrier.exists():
            carrier.touch()
        os.utime(carrier, (now, now), follow_symlinks=False)
    return len(restored)


def stage_out_dirs(dvc_yaml: str | Path = "dvc.yaml") -> dict[str, list[str]]:
    """``{stage: [its output folders]}`` from ``dvc.yaml`` (empty without one)."""
    import yaml

    path = Path(dvc_yaml)
    if not path.is_file():
        return {}
    stages = (yaml.safe_load(path.read_text()) or {}).get("stages", {})
    return {
        name: [next(iter(o)) if isinstance(o, dict) else o for o in stage.get("outs", [])]
        for name, stage in stages.items()
    }
