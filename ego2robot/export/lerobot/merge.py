"""Merging LeRobot v3.0 datasets of the same layout (our per-(source, morphology) exports) into
one dataset a cross-embodiment policy trains on (:func:`merge_datasets`; docs/merge.md).

lerobot's own ``aggregate_datasets`` wants one ``robot_type`` and cannot merge morphologies,
and ``lerobot-train`` has no per-episode sampling weights, so this module does both by hand,
on pyarrow alone (no lerobot import, no video decoding):

- videos are copied byte for byte: each input video file referenced by a merged episode
  becomes one output file (chunk/file indices renumbered); every episode keeps its
  ``from_timestamp``/``to_timestamp`` into that file;
- data rows are rewritten with ``episode_index``, ``index`` and ``task_index`` remapped
  (tasks united by their text, in order of first appearance); the other columns, the
  per-frame ``embodiment`` string included, stay as they are;
- ``meta/episodes`` keeps each episode's metadata columns and statistics and adds
  ``source_dataset`` (the input's ``source/morphology``), ``source_dataset_episode_index``
  and ``repeat_index``; the statistics of the remapped columns are recomputed, and
  ``meta/stats.json`` is re-aggregated from the episode statistics
  (:mod:`ego2robot.export.lerobot.stats`, as lerobot does);
- with a mixing manifest (:mod:`ego2robot.export.manifests`), each input's episodes are
  repeated a whole number of times so the frame shares come as close to the manifest's
  weights (renormalised over the inputs given) as integer repetition allows; a repeated
  episode points at the same video range, its data rows are duplicated with new indices.

Inputs must agree on fps, codebase version and the whole ``features`` dict (names, dtypes,
shapes, video info); anything else is refused with a one-line :class:`InputError` naming the
input's file. ``robot_type`` is the common one of the inputs that give frames, else ``null`` (lerobot's own value for
"no robot type"; it reads the key but never checks it outside its aggregation).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ego2robot.errors import Ego2RobotError, InputError
from ego2robot.export.lerobot.layout import (
    CODEBASE_VERSION,
    DATA_PATH,
    INFO_PATH,
    STATS_PATH,
    TASKS_PATH,
    VIDEO_PATH,
    advance,
)
from ego2robot.export.lerobot.stats import aggregate, stats_lists, vector_stats
from ego2robot.export.lerobot.tables import PARQUET_OPTIONS, RollingParquet, tasks_table, write_episodes
from ego2robot.io.atomic import atomic_dir
from ego2robot.progress import progress

#: the columns the merge rewrites per frame (their episode statistics are recomputed)
REMAPPED = ("episode_index", "index", "task_index")
#: the episodes-table columns the merge adds
ADDED_COLUMNS = ("source_dataset", "source_dataset_episode_index", "repeat_index")
DEFAULT_MAX_REPEAT = 10


@dataclass
class Input:
    """One input dataset as read from disk (its tables but not its data rows)."""

    root: Path
    info: dict[str, Any]
    episodes: list[dict[str, Any]]  # meta/episodes rows, by episode_index
    tasks: list[str]  # by task_index
    schema: pa.Schema | None  # of its data files (None without a data file)
    name: str = ""
    frames: int = 0
    repetition: int = 1
    weight: float | None = None
    asked_share: float | None = None
    video_files: dict[str, dict[tuple[int, int], tuple[int, int]]] = field(default_factory=dict)

    @property
    def info_path(self) -> Path:
        return self.root / INFO_PATH

    @property
    def video_keys(self) -> list[str]:
        return [k for k, ft in self.info["features"].items() if ft.get("dtype") == "video"]


# Exports before issue 40 named the camera observation.camera.{intrinsics,extrinsics}, which
# lerobot feeds to policies as robot state; they are refused, not read under the old names.
LEGACY_CAMERA_PREFIX = "observation.camera."


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(path, f"not a readable JSON file ({type(exc).__name__}: {exc})".replace("\n", " ")) from exc


def _read_parquets(folder: Path, root: Path) -> pa.Table:
    files = sorted(folder.glob("chunk-*/file-*.parquet"))
    if not files:
        raise InputError(root, f"has no {folder.relative_to(root)}/chunk-*/file-*.parquet")
    tables = [pq.read_table(p) for p in files]
    return pa.concat_tables(tables) if len(tables) > 1 else tables[0]


def read_input(root: str | Path) -> Input:
    """A dataset's info.json, episodes and tasks tables, checked for what the merge relies on."""
    root = Path(root)
    info = _read_json(root / INFO_PATH)
    if not isinstance(info, dict) or not isinstance(info.get("features"), dict):
        raise InputError(root / INFO_PATH, "has no 'features' mapping: not a LeRobot dataset's info.json")
    legacy = sorted(k for k in info["features"] if k.startswith(LEGACY_CAMERA_PREFIX))
    if legacy:
        raise InputError(
            root / INFO_PATH,
            f"has {legacy}: written before the camera keys became camera.* (issue 40); "
            "rerun the export (snakemake reruns it, its code changed)",
        )
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise InputError(
            root / INFO_PATH, f"codebase_version {info.get('codebase_version')!r}, the merge reads {CODEBASE_VERSION}"
        )
    episodes = _read_parquets(root / "meta/episodes", root).to_pylist()
    episodes.sort(key=lambda row: row["episode_index"])
    if [row["episode_index"] for row in episodes] != list(range(info.get("total_episodes", -1))):
        raise InputError(
            root / "meta/episodes",
            f"episode_index is not 0..{info.get('total_episodes')} - 1 (total_episodes of meta/info.json)",
        )
    try:
        tasks = pq.read_table(root / TASKS_PATH).to_pydict()
    except OSError as exc:
        raise InputError(root / TASKS_PATH, f"not readable ({exc})".replace("\n", " ")) from exc
    text_key = next((k for k in tasks if k != "task_index"), None)
    by_index = sorted(zip(tasks["task_index"], tasks[text_key] if text_key else [], strict=True))
    if [i for i, _ in by_index] != list(range(len(by_index))):
        raise InputError(root / TASKS_PATH, "task_index is not 0..n - 1")
    data_files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    schema = pq.read_schema(data_files[0]).remove_metadata() if data_files else None
    extra = info.get("ego2robot") or {}
    name = f"{extra['source']}/{extra['morphology']}" if extra.get("source") and extra.get("morphology") else root.name
    frames = int(sum(row["length"] for row in episodes))
    if frames != info.get("total_frames"):
        raise InputError(root / INFO_PATH, f"total_frames {info.get('total_frames')} but its episodes hold {frames}")
    return Input(root, info, episodes, [t for _, t in by_index], schema, name=name, frames=frames)


def _describe(ft: dict[str, Any]) -> str:
    parts = [f"dtype {ft.get('dtype')}", f"shape {ft.get('shape')}", f"names {ft.get('names')}"]
    if ft.get("info") is not None:
        parts.append(f"info {json.dumps(ft['info'], sort_keys=True)}")
    return ", ".join(parts)


def check_compatible(inputs: list[Input]) -> None:
    """Refuse (one line, naming the odd input's info.json) when fps or a feature differs."""
    first = inputs[0]
    for other in inputs[1:]:
        where = other.info_path
        if float(other.info.get("fps", -1)) != float(first.info.get("fps", -1)):
            raise InputError(
                where, f"fps {other.info.get('fps')} differs from {first.info.get('fps')} of {first.info_path}"
            )
        a, b = first.info["features"], other.info["features"]
        if set(a) != set(b):
            raise InputError(
                where,
                f"features differ from {first.info_path}: missing {sorted(set(a) - set(b))}, "
                f"extra {sorted(set(b) - set(a))}",
            )
        for key in a:
            if a[key] != b[key]:
                what = "video info / frame size" if a[key].get("dtype") == "video" else "feature"
                raise InputError(
                    where,
                    f"{what} '{key}' ({_describe(b[key])}) differs from {first.info_path} ({_describe(a[key])})",
                )
        if first.schema is not None and other.schema is not None and not other.schema.equals(first.schema):
            raise InputError(other.root / "data", f"data columns differ in type from {first.root / 'data'}")
    stats_columns = {
        inp.root: sorted(c for c in inp.episodes[0] if c.startswith("stats/")) for inp in inputs if inp.episodes
    }
    if len({tuple(v) for v in stats_columns.values()}) > 1:
        root_a, cols_a = next(iter(stats_columns.items()))
        odd = next(r for r, c in stats_columns.items() if c != cols_a)
        raise InputError(odd / "meta/episodes", f"episode statistics columns differ from {root_a / 'meta/episodes'}")
    if not first.video_keys:
        raise InputError(first.info_path, "has no video feature; the merge copies video files and needs one")
    names = [inp.name for inp in inputs]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(
            next(inp.info_path for inp in inputs[1:] if inp.name == dup), f"dataset '{dup}' is given twice"
        )


def manifest_weights(path: str | Path, inputs: list[Input]) -> dict[str, Any]:
    """Each input's weight from a mixing manifest's Ego2R rows (matched by ``source/morphology``
    name, else by location); sets ``weight`` and ``asked_share`` on the inputs."""
    path = Path(path)
    m = _read_json(path)
    rows = m.get("datasets") if isinstance(m, dict) else None
    if not isinstance(rows, list):
        raise InputError(path, "has no 'datasets' list: not a mixing manifest (ego2robot.export.manifests)")
    for inp in inputs:
        row = next((r for r in rows if r.get("name") == inp.name), None)
        if row is None:
            row = next(
                (r for r in rows if r.get("location") and Path(r["location"]).resolve() == inp.root.resolve()), None
            )
        if row is None or not isinstance(row.get("weight"), int | float) or row["weight"] < 0:
            names = [r.get("name") for r in rows if r.get("group") == "ego2robot"]
            raise InputError(
                path, f"has no row with a weight for dataset '{inp.name}' ({inp.root}); its Ego2R rows: {names}"
            )
        inp.weight = float(row["weight"])
    total = sum(inp.weight for inp in inputs)
    if total <= 0:
        raise InputError(path, f"gives weight 0 to every dataset merged ({[inp.name for inp in inputs]})")
    for inp in inputs:
        inp.asked_share = inp.weight / total
    merged = {inp.name for inp in inputs}
    return {
        "path": str(path),
        "name": m.get("name"),
        "ratio": m.get("ratio"),
        "shares": m.get("shares"),
        "weights_merged": sum(inp.weight for inp in inputs),
        "not_merged": [r.get("name") for r in rows if r.get("name") not in merged],
    }


def repetitions(frames: list[int], shares: list[float], max_repeat: int) -> list[int]:
    """Whole repetition counts r_i (0 where the share is 0 or the dataset empty, else 1 to
    ``max_repeat``) whose frame shares r_i F_i / Σ r_j F_j come closest (least total absolute
    error, then fewest frames) to ``shares`` renormalised over the datasets that can take one.

    Candidates: every scale that gives one dataset k exactly r_k = 1..max_repeat, the others
    rounded to it (clamped to [1, max_repeat])."""
    live = [i for i, (f, s) in enumerate(zip(frames, shares, strict=True)) if f > 0 and s > 0]
    out = [0] * len(frames)
    if not live:
        return out
    total_share = sum(shares[i] for i in live)
    target = {i: shares[i] / total_share for i in live}

    def cost(r: dict[int, int]) -> tuple[float, int]:
        n = sum(r[i] * frames[i] for i in live)
        return sum(abs(r[i] * frames[i] / n - target[i]) for i in live), n

    best = {i: 1 for i in live}
    best_cost = cost(best)
    for k in live:
        for rk in range(1, max_repeat + 1):
            scale = rk * frames[k] / target[k]  # total frames that give k its share with r_k
            r = {i: min(max_repeat, max(1, round(scale * target[i] / frames[i]))) for i in live}
            r[k] = rk
            c = cost(r)
            if (round(c[0], 12), c[1]) < (round(best_cost[0], 12), best_cost[1]):
                best, best_cost = r, c
    for i in live:
        out[i] = best[i]
    return out


def _assign_video_files(inputs: list[Input], video_keys: list[str], chunks_size: int) -> None:
    """Output (chunk, file) for every input video file a merged episode references."""
    for key in video_keys:
        position = (0, 0)
        started = False
        for inp in inputs:
            used = sorted(
                {(row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"]) for row in inp.episodes}
                if inp.repetition
                else set()
            )
            mapping = {}
            for src in used:
                if started:
                    position = advance(*position, chunks_size)
                mapping[src] = position
                started = True
            inp.video_files[key] = mapping


class _DataRows:
    """An input's data rows per episode, reading one data file at a time."""

    def __init__(self, inp: Input) -> None:
        self.inp = inp
        self.loaded: tuple[int, int] | None = None
        self.table: pa.Table | None = None

    def episode(self, row: dict[str, Any]) -> pa.Table:
        key = (row["data/chunk_index"], row["data/file_index"])
        path = self.inp.root / DATA_PATH.format(chunk_index=key[0], file_index=key[1])
        if self.loaded != key:
            try:
                self.table = pq.read_table(path).replace_schema_metadata(None)
            except OSError as exc:
                raise InputError(path, f"not readable ({exc})".replace("\n", " ")) from exc
            self.loaded = key
        first = self.table.column("index")[0].as_py() if self.table.num_rows else 0
        start, length = row["dataset_from_index"] - first, row["length"]
        piece = self.table.slice(max(start, 0), length)
        episode = np.asarray(piece.column("episode_index"))
        index = np.asarray(piece.column("index"))
        if (
            start < 0
            or piece.num_rows != length
            or (episode != row["episode_index"]).any()
            or (index != np.arange(row["dataset_from_index"], row["dataset_to_index"])).any()
        ):
            raise InputError(
                path,
                f"rows of episode {row['episode_index']} are not at index "
                f"{row['dataset_from_index']}..{row['dataset_to_index']} as meta/episodes says",
            )
        return piece


def _episode_stats(row: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, value in row.items():
        if name.startswith("stats/"):
            feature, stat = name[len("stats/") :].rsplit("/", 1)
            out.setdefault(feature, {})[stat] = np.asarray(value, dtype=np.int64 if stat == "count" else np.float64)
    return out


def merge_datasets(
    out_dir: str | Path,
    dataset_dirs: list[str | Path],
    *,
    manifest: str | Path | None = None,
    max_repeat: int = DEFAULT_MAX_REPEAT,
) -> dict:
    """Merge the LeRobot v3.0 datasets ``dataset_dirs`` into ``out_dir`` (written atomically,
    an existing one replaced whole); return the merged info.json.

    With ``manifest`` (a mixing manifest's JSON), each input is repeated a whole number of
    times (at most ``max_repeat``) to match its weight; without, each is taken once. The
    chunk size and the data / video file-size targets are the first input's. Raises
    :class:`InputError` for an unreadable or incompatible input or manifest."""
    if not dataset_dirs:
        raise Ego2RobotError("merge-datasets: no dataset given")
    if max_repeat < 1:
        raise Ego2RobotError(f"merge-datasets: --max-repeat must be at least 1, got {max_repeat}")
    out_dir = Path(out_dir)
    inputs = [read_input(d) for d in dataset_dirs]
    for inp in inputs:
        a, b = inp.root.resolve(), out_dir.resolve()
        if a == b or a in b.parents or b in a.parents:
            raise InputError(out_dir, f"the output overlaps the input {inp.root}; write the merge elsewhere")
    check_compatible(inputs)
    mix = manifest_weights(manifest, inputs) if manifest is not None else None
    if mix is not None:
        counts = repetitions([i.frames for i in inputs], [i.asked_share for i in inputs], max_repeat)
        for inp, r in zip(inputs, counts, strict=True):
            inp.repetition = r
    merged_frames = sum(inp.repetition * inp.frames for inp in inputs)
    if merged_frames == 0:
        raise InputError(inputs[0].root, "no episode to merge: every input is empty or has weight 0")
    first = inputs[0]
    chunks_size = int(first.info["chunks_size"])
    data_mb = float(first.info["data_files_size_in_mb"])
    video_keys = first.video_keys
    _assign_video_files(inputs, video_keys, chunks_size)
    schema = next(inp.schema for inp in inputs if inp.schema is not None and inp.repetition)

    tasks: dict[str, int] = {}
    for inp in inputs:
        if inp.repetition:
            for task in inp.tasks:
                tasks.setdefault(task, len(tasks))
    rows: list[dict[str, Any]] = []
    stats: dict[str, list[dict[str, np.ndarray]]] = {}
    total = 0
    with atomic_dir(out_dir) as root:
        for inp in inputs:
            for key, mapping in inp.video_files.items():
                for (c, f), (oc, of) in mapping.items():
                    src = inp.root / VIDEO_PATH.format(video_key=key, chunk_index=c, file_index=f)
                    dst = root / VIDEO_PATH.format(video_key=key, chunk_index=oc, file_index=of)
                    if not src.is_file():
                        raise InputError(src, "is missing; meta/episodes references it")
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
        data_files = RollingParquet(root, schema, data_mb, chunks_size)
        try:
            work = [(inp, p, row) for inp in inputs for p in range(inp.repetition) for row in inp.episodes]
            readers = {id(inp): _DataRows(inp) for inp in inputs}
            # an input's task_index -> the merged one
            luts = {
                id(inp): np.array([tasks[t] for t in inp.tasks], dtype=np.int64) for inp in inputs if inp.repetition
            }
            for inp, repeat, row in progress(work, desc="merge", unit="episode"):
                lut = luts[id(inp)]
                piece = readers[id(inp)].episode(row)
                n, new_episode = piece.num_rows, len(rows)
                new = {
                    "episode_index": np.full(n, new_episode, np.int64),
                    "index": np.arange(total, total + n, dtype=np.int64),
                    "task_index": lut[np.asarray(piece.column("task_index"))],
                }
                for name, values in new.items():
                    piece = piece.set_column(piece.schema.get_field_index(name), name, pa.array(values, pa.int64()))
                chunk_d, file_d = data_files.write(piece.cast(schema))
                episode_stats = _episode_stats(row)
                for name, values in new.items():
                    if name in episode_stats:
                        episode_stats[name] = vector_stats(values.reshape(n, 1))
                out_row = {k: v for k, v in row.items() if not k.startswith(("stats/", "meta/episodes/"))}
                out_row.update(
                    {
                        "episode_index": new_episode,
                        "data/chunk_index": chunk_d,
                        "data/file_index": file_d,
                        "dataset_from_index": total,
                        "dataset_to_index": total + n,
                        "source_dataset": inp.name,
                        "source_dataset_episode_index": row["episode_index"],
                        "repeat_index": repeat,
                    }
                )
                for key in video_keys:
                    c, f = inp.video_files[key][(row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"])]
                    out_row[f"videos/{key}/chunk_index"], out_row[f"videos/{key}/file_index"] = c, f
                for feature, values in episode_stats.items():
                    out_row.update({f"stats/{feature}/{s}": np.asarray(v).tolist() for s, v in values.items()})
                    stats.setdefault(feature, []).append(values)
                rows.append(out_row)
                total += n
        finally:
            data_files.close()
        data_files.finish()
        columns = list(dict.fromkeys(k for row in rows for k in row))
        rows = [{k: row.get(k) for k in columns} for row in rows]  # a column one input lacks: null
        write_episodes(root, rows, video_keys[0], data_mb, chunks_size)
        pq.write_table(tasks_table(tasks), root / TASKS_PATH, **PARQUET_OPTIONS)
        aggregated = {key: stats_lists(aggregate(values)) for key, values in stats.items()}
        (root / STATS_PATH).write_text(json.dumps(aggregated, indent=4) + "\n")
        info = _merged_info(inputs, first, len(rows), total, len(tasks), mix)
        (root / INFO_PATH).write_text(json.dumps(info, indent=4, ensure_ascii=False) + "\n")
    return info


def _merged_info(
    inputs: list[Input], first: Input, episodes: int, frames: int, num_tasks: int, mix: dict | None
) -> dict[str, Any]:
    robot_types = list(dict.fromkeys(inp.info.get("robot_type") for inp in inputs if inp.repetition * inp.frames))
    blocks = [inp.info.get("ego2robot") or {} for inp in inputs]
    templates = {b.get("prompt_template") for b in blocks}
    rows = []
    for inp, block in zip(inputs, blocks, strict=True):
        rows.append(
            {
                "name": inp.name,
                "location": str(inp.root),
                "robot_type": inp.info.get("robot_type"),
                "embodiment": block.get("embodiment"),
                "episodes": len(inp.episodes),
                "frames": inp.frames,
                "weight": inp.weight,
                "asked_share": inp.asked_share,
                "repetition": inp.repetition,
                "merged_frames": inp.repetition * inp.frames,
                "achieved_share": inp.repetition * inp.frames / frames,
            }
        )
    error = max(abs(r["achieved_share"] - r["asked_share"]) for r in rows) if mix is not None else None
    extra = {
        "merged": True,
        "inputs": rows,
        "embodiments": sorted({r["embodiment"] for r in rows if r["embodiment"] and r["merged_frames"]}),
        "prompt_template": templates.pop() if len(templates) == 1 else None,
        "manifest": None if mix is None else {**mix, "max_abs_share_error": error},
    }
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_types[0] if len(robot_types) == 1 else None,
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": num_tasks,
        "chunks_size": first.info["chunks_size"],
        "data_files_size_in_mb": first.info["data_files_size_in_mb"],
        "video_files_size_in_mb": first.info["video_files_size_in_mb"],
        "fps": first.info["fps"],
        "splits": {"train": f"0:{episodes}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": first.info["features"],
        "ego2robot": extra,
    }
