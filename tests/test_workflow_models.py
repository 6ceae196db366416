"""The model plug-ins inside the workflow: `snakemake` on the synthetic demo (small) with
`masks.segmenter: sam3` and `depth.estimator: depth_anything` on tiny random checkpoints,
end to end and offline; and a missing checkpoint folder failing its job in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests import tiny_models
from tests.helpers import PROFILE, SMALL_SYNTHETIC, copy_repo, network_blocked_env, set_params, snakemake


def _models_config(sam3: str, depth: str) -> dict:
    return {
        "sources": {"synthetic": SMALL_SYNTHETIC},
        "robots": {"use": ["viperx"]},
        "masks": {"segmenter": "sam3", "settings": {"sam3": {"checkpoint": sam3, "prompt": "text+points"}}},
        "depth": {"estimator": "depth_anything", "settings": {"depth_anything": {"checkpoint": depth}}},
    }


@pytest.mark.slow
def test_sam3_and_depth_anything_run_through_the_workflow(tmp_path):
    from ego2robot.io import visual as visual_io

    sam3 = tiny_models.sam3_video(tmp_path / "sam3")
    depth = tiny_models.depth_anything(tmp_path / "depth_anything")
    repo = copy_repo(tmp_path / "repo")
    set_params(repo, _models_config(str(sam3), str(depth)))
    env, attempts = network_blocked_env(tmp_path / "network")
    snakemake(repo, *PROFILE, env=env)
    assert attempts.read_text() == ""  # nothing tried to download
    meta = json.loads((repo / "data/episodes/synthetic/right-000/episode.json").read_text())
    shape = (meta["num_frames"], meta["height"], meta["width"])
    masks = visual_io.open_masks(repo / "data/visual/synthetic/right-000/masks.npz")
    assert masks.shape == shape
    scene = visual_io.read_depth(repo / "data/visual/synthetic/right-000/depth.npz")
    assert scene.kind == "model" and scene.depth.shape == shape and not np.isnan(scene.depth.astype(np.float32)).any()
    assert (repo / "data/robot/synthetic/right-000/viperx/composite.mp4").is_file()
    assert (repo / "data/manifests").is_dir()  # the rest of the workflow ran as usual


@pytest.mark.slow
def test_a_missing_checkpoint_fails_its_job_in_one_line(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    missing = tmp_path / "no_such_model"
    depth = tiny_models.depth_anything(tmp_path / "depth_anything")
    set_params(repo, _models_config(str(missing), str(depth)))
    result = snakemake(repo, *PROFILE, "--keep-going", "data/visual/synthetic/right-000/masks.npz", check=False)
    assert result.returncode != 0
    failures = json.loads((repo / "data/failures.json").read_text())
    (failure,) = [f for f in failures if f["log"].startswith("logs/masks/synthetic/right-000")]
    assert failure["error"] == f"params.yaml: masks.settings.sam3.checkpoint: checkpoint folder not found: {missing}"
    assert not (repo / "data/visual/synthetic/right-000/masks.npz").exists()
