"""The workflow end to end (the shared finished run: a one-hand and a two-hand episode, a
single-arm and a bimanual morphology): every (source, morphology) exported, loaded with the real lerobot
package (in its own environment), frame counts matching the curation times the speed factor,
decoded frames matching the composited video, the three manifests. (The second run in a fresh
copy that must give identical outputs is tests/test_crash_safety.py's killed-and-resumed run.)"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from ego2robot.export import speed
from ego2robot.io import video
from ego2robot.io.curated import read_curated
from tests.helpers import REPO, SHARED_MORPHOLOGIES
from tests.lerobot_load import command_env

LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
LEROBOT_READY = REPO / ".venv-lerobot" / ".lerobot-installed"  # written by `make lerobot-env` when complete


@pytest.fixture(scope="module")
def demo(finished_run):
    """The shared finished run (``make demo``'s ``snakemake --cores 2`` on a small configuration)."""
    return finished_run.repo


def _params(repo):
    return yaml.safe_load((repo / "params.yaml").read_text())


def _morphologies(params) -> list[str]:
    use = params["robots"]["use"]
    return params["robots"]["sets"][use] if isinstance(use, str) else use


@pytest.mark.slow
def test_every_dataset_is_exported_with_curated_frames_times_the_speed_factor(demo):
    params = _params(demo)
    factor = params["sources"]["synthetic"]["speed_factor"]
    morphologies = _morphologies(params)
    assert morphologies == SHARED_MORPHOLOGIES
    assert sorted(p.name for p in (demo / "data/export/synthetic").iterdir()) == sorted(morphologies)
    for m in morphologies:
        root = demo / "data/export/synthetic" / m
        info = json.loads((root / "meta/info.json").read_text())
        curated = read_curated(demo / "data/curate/synthetic" / m)
        assert info["ego2robot"]["curated_frames"] == sum(int(v.sum()) for v in curated.values())
        episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
        mode = params["export"]["speed_mode"]
        gap = round(params["export"]["max_join_gap_s"] * 15)
        floor = speed.floor_frames(params["export"]["min_episode_s"], info["fps"])
        assert info["ego2robot"]["min_episode_frames"] == floor and info["ego2robot"]["max_join_gap_frames"] == gap
        dropped = 0
        for name, mask in curated.items():
            # the speed selection keeps curated x factor within one frame; of its stretches,
            # those shorter than the floor are dropped, the others exported whole
            picks = speed.select_frames(mask, factor, mode)
            assert abs(len(picks) - mask.sum() * factor) <= 1, (m, name)
            stretches = [len(g) for g in speed.split_at_gaps(picks, mask, gap)]
            exported = sorted(e["length"] for e in episodes if e["source_episode"] == name)
            assert exported == sorted(n for n in stretches if n >= floor), (m, name)
            dropped += sum(n for n in stretches if n < floor)
        assert min((e["length"] for e in episodes), default=floor) >= floor
        # No observation key is constant over the dataset (the camera's are not observations:
        # LeRobot would feed them to a policy as robot state)
        stats = json.loads((root / "meta/stats.json").read_text())
        observations = [k for k in info["features"] if k.startswith("observation.") and k != "observation.images.ego"]
        assert observations == ["observation.state"], observations
        for key in observations:
            assert max(stats[key]["std"]) > 0, (m, key)
        assert {"camera.intrinsics", "camera.extrinsics", "valid"} <= set(info["features"])
        assert info["ego2robot"]["short_episodes_dropped"]["frames"] == dropped
        assert info["fps"] == pytest.approx(15 * factor) and info["total_frames"] == sum(e["length"] for e in episodes)
        report = json.loads((demo / "data/curate/synthetic" / m / "report.json").read_text())
        assert report["frames"]["kept"] == info["ego2robot"]["curated_frames"]
        assert info["ego2robot"]["unaudited_episodes"] == sorted(curated)  # the offline demo has no VLM


@pytest.mark.slow
@pytest.mark.skipif(not LEROBOT_READY.is_file(), reason="no lerobot environment: run `make lerobot-env` (needs FFmpeg)")
def test_real_lerobot_loads_every_demo_export(demo, tmp_path):
    params = _params(demo)
    morphologies = sorted(p.name for p in (demo / "data/export/synthetic").iterdir())
    assert morphologies == sorted(_morphologies(params))
    spec = []
    for m in morphologies:
        total = json.loads((demo / "data/export/synthetic" / m / "meta/info.json").read_text())["total_frames"]
        spec.append(
            {
                "root": str(demo / "data/export/synthetic" / m),
                "repo_id": f"local/synthetic_{m}",
                "indices": [0, total // 2, total - 1],
            }
        )
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    result = subprocess.run(
        [str(LEROBOT_PYTHON), str(REPO / "tests/lerobot_load.py"), "--batch", str(tmp_path / "spec.json")],
        capture_output=True,
        text=True,
        env=command_env(tmp_path / "cache"),
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    loaded = json.loads(result.stdout.strip().splitlines()[-1])
    factor = params["sources"]["synthetic"]["speed_factor"]
    for m, s, got in zip(morphologies, spec, loaded):
        root = demo / "data/export/synthetic" / m
        info = json.loads((root / "meta/info.json").read_text())
        assert got["len"] == info["total_frames"] == got["total_frames"]
        assert got["fps"] == pytest.approx(15 * factor)
        assert set(got["features"]) == set(info["features"])
        data = pq.read_table(root / "data/chunk-000/file-000.parquet").to_pylist()
        episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
        curated = read_curated(demo / "data/curate/synthetic" / m)
        for index, item in zip(s["indices"], got["items"]):
            row = data[index]
            assert item["episode_index"] == row["episode_index"] and item["frame_index"] == row["frame_index"]
            assert np.allclose(item["observation.state"], row["observation.state"], atol=1e-6)
            assert np.allclose(item["action"], row["action"], atol=1e-6)
            assert item["embodiment"] == f"h2r_{m}" and item["valid"] == row["valid"]
            ep = episodes[row["episode_index"]]
            meta = json.loads((demo / "data/episodes/synthetic" / ep["source_episode"] / "episode.json").read_text())
            assert item["task"] == meta["instruction"]
            # The decoded frame is the composited frame the speed selection picked.
            mask = curated[ep["source_episode"]]
            stretch = next(
                g
                for g in speed.split_at_gaps(
                    speed.select_frames(mask, factor, params["export"]["speed_mode"]),
                    mask,
                    round(params["export"]["max_join_gap_s"] * 15),
                )
                if g[0] == ep["source_start_frame"]
            )
            source_frame = int(stretch[row["frame_index"]])
            composite = video.read_frames(demo / "data/robot/synthetic" / ep["source_episode"] / m / "composite.mp4")
            expected = composite[source_frame].astype(float).mean(axis=(0, 1)) / 255.0
            assert item["observation.images.ego"]["shape"] == [3, meta["height"], meta["width"]]
            assert np.allclose(item["observation.images.ego"]["mean"], expected, atol=3 / 255), (m, index)


@pytest.mark.slow
def test_three_manifests_follow_their_ratios(demo):
    params = _params(demo)
    for ratio in params["mix"]["ratios"]:
        m = json.loads((demo / "data/manifests" / f"{ratio['name']}.json").read_text())
        weights = [d["weight"] for d in m["datasets"]]
        assert sum(weights) == pytest.approx(1.0)
        ego = sum(d["weight"] for d in m["datasets"] if d["group"] == "ego2robot")
        assert ego == pytest.approx(ratio["ego2robot"] / (ratio["ego2robot"] + ratio["robot"]))
        assert sum(d["group"] == "ego2robot" for d in m["datasets"]) == len(_morphologies(params))
        assert (demo / "data/manifests" / f"{ratio['name']}.md").read_text().startswith("# Mix")
