"""Load a dataset with the real lerobot and print what it sees, as one JSON line.

Run with the lerobot interpreter (``.venv-lerobot/bin/python``), offline::

    HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 python tests/lerobot_load.py ROOT REPO_ID [INDEX ...]
    python tests/lerobot_load.py --meta-only ROOT REPO_ID
    python tests/lerobot_load.py --batch SPEC.json   # [{"root", "repo_id", "indices"}, ...] in one process

The last stdout line is ``{"len", "fps", "total_episodes", "total_frames", "features",
"items": [...]}``; each item has ``index`` and every key of ``dataset[index]``: tensors as
lists, strings as they are, video frames as ``{"shape": [3, H, W], "mean": [r, g, b]}``
(per-channel mean in [0, 1]). ``--meta-only`` loads ``LeRobotDatasetMetadata`` alone (no
data or video read) and prints ``{"total_episodes", "total_frames", "fps", "features",
"tasks", "episodes"}``.

Only this interpreter imports lerobot; the project's tests call it as a subprocess
(:func:`command_env` gives the environment: offline, caches in a given folder).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def command_env(cache_dir: str | Path) -> dict[str, str]:
    """The environment for running this script offline with every cache under ``cache_dir``."""
    cache_dir = Path(cache_dir)
    return {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
        "HF_HOME": str(cache_dir / "hf"),
        "HF_LEROBOT_HOME": str(cache_dir / "lerobot"),
        "TOKENIZERS_PARALLELISM": "false",
    }


def _value(value, is_video: bool):
    import torch

    if isinstance(value, torch.Tensor):
        if is_video:
            return {"shape": list(value.shape), "mean": value.float().mean(dim=(-2, -1)).tolist()}
        return value.tolist()
    return value


def load(root: str, repo_id: str, indices: list[int]) -> dict:
    """What ``LeRobotDataset(repo_id, root=root)`` holds, and its items at ``indices``."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    video_keys = set(ds.meta.video_keys)
    items = [{"index": i, **{k: _value(v, k in video_keys) for k, v in ds[i].items()}} for i in indices]
    return {
        "len": len(ds),
        "fps": ds.fps,
        "total_episodes": ds.meta.total_episodes,
        "total_frames": ds.meta.total_frames,
        "features": sorted(ds.features),
        "items": items,
    }


def main(argv: list[str]) -> int:
    if argv[:1] == ["--batch"]:
        spec = json.loads(Path(argv[1]).read_text())
        sys.stdout.write(json.dumps([load(s["root"], s["repo_id"], s["indices"]) for s in spec]) + "\n")
        return 0
    meta_only = "--meta-only" in argv
    args = [a for a in argv if a != "--meta-only"]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    root, repo_id, indices = args[0], args[1], [int(a) for a in args[2:]]
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    if meta_only:
        meta = LeRobotDatasetMetadata(repo_id, root=root)
        out = {
            "total_episodes": meta.total_episodes,
            "total_frames": meta.total_frames,
            "fps": meta.fps,
            "features": sorted(meta.features),
            "tasks": [str(t) for t in meta.tasks.index],
            "episodes": len(meta.episodes),
        }
    else:
        out = load(root, repo_id, indices)
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
