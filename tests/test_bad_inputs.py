"""The bad-input matrix on a small workflow run with --keep-going: each bad file fails only
the jobs that depend on it, with one line naming the file and the problem (listed in
data/failures.json); merely unusable data becomes a curation reason; every other job
finishes; nothing half-written remains; nothing a file name smuggles in is ever run."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
import zarr

from tests import dataset_builders as build
from tests.helpers import copy_repo, snakemake
from tests.vlm_server import Script, serve_script

PROFILE = ("--cores", "2", "--workflow-profile", "workflow/profiles/default", "--configfile", "bad.yaml")
# Every shell construct a file name could smuggle in (spaces, both quotes, a semicolon, a
# command substitution, backticks), one name holding them all (each name is an episode that
# runs the whole workflow, so one costs a tenth of this module's run less than two).
SHELL_NAMES = ['has space; quote\'d "name" $(touch pwned) semi;colon `touch pwned2`']

# (source, episode id or its prefix) → the one-line error its ingest job must log.
EXPECTED_FAILURES = {
    ("broken", "truncated-video"): r"broken/truncated-video/rgb\.mp4: not a readable video",
    ("broken", "zero-frames"): r"broken/zero-frames/episode\.json: num_frames must be >= 1, got 0",
    ("broken", "count-mismatch"): r"broken/count-mismatch/rgb\.mp4: has 15 frames, episode\.json says 20",
    ("broken", "negative-fx"): r"broken/negative-fx/episode\.json: intrinsics K must be a finite 3x3 with fx, fy > 0",
    (
        "broken",
        "absurd-fx",
    ): r"broken/absurd-fx/episode\.json: intrinsics K give a .* field of view .* outside \[5\.0, 170\.0\]",
    ("broken", "no-hand"): r"broken/no-hand/hands\.parquet: no valid row for the right hand",
    ("egodex", "basic_pick_place--1"): r"1\.hdf5: missing key 'camera/intrinsic'",
    ("egodex", "basic_pick_place--2"): r"2\.hdf5: 'transforms/camera' has shape \(15, 3\), expected \(T, 4, 4\)",
    (
        "egodex",
        "basic_pick_place--3",
    ): r"3\.hdf5: 'transforms/camera' of shape \(1000000000, 4, 4\) is larger than the 4 GiB limit",
    ("egoverse", "episode_0002"): r"episode_0002\.zarr: missing key 'obs_head_pose'",
    ("egoverse", "episode_0003"): r"episode_0003\.zarr: '.*' of shape \(.*\) is larger than the 4 GiB limit",
}
UNUSABLE = ["good", "nan-keypoints", "inf-keypoints", "one-frame", "two-frames", "unreachable"]


def _build_sources(raw):
    ep = build.small_episode("right-000")
    K = np.asarray(ep.meta.K)
    broken = raw / "broken"
    build.build_folder_episode(broken, "truncated-video", ep, truncate_video=True)
    build.build_folder_episode(broken, "zero-frames", ep, frames=1, meta_frames=0)
    build.build_folder_episode(broken, "count-mismatch", ep, meta_frames=ep.meta.num_frames + 5)
    build.build_folder_episode(broken, "negative-fx", ep, K=K * [[-1, 1, 1], [1, 1, 1], [1, 1, 1]])
    build.build_folder_episode(
        broken, "absurd-fx", ep, K=np.diag([1e7, 1e7, 1.0]) + K * [[0, 0, 1], [0, 0, 1], [0, 0, 0]]
    )
    build.build_folder_episode(broken, "no-hand", ep, valid=False)
    unusable = raw / "unusable"
    build.build_folder_episode(unusable, "good", ep)
    build.build_folder_episode(unusable, "nan-keypoints", ep, bad_keypoints=np.nan)
    build.build_folder_episode(unusable, "inf-keypoints", ep, bad_keypoints=np.inf)
    build.build_folder_episode(unusable, "one-frame", ep, frames=1)
    build.build_folder_episode(unusable, "two-frames", ep, frames=2)
    build.build_folder_episode(unusable, "unreachable", ep, keypoints_shift=[0.0, 0.0, 25.0])
    for name in SHELL_NAMES:
        build.build_folder_episode(raw / "names", name, ep)
    build.build_egodex(raw / "egodex", ep, index=0)
    build.build_egodex(raw / "egodex", ep, index=1, drop="camera/intrinsic")
    build.build_egodex(raw / "egodex", ep, index=2, bad_shape="transforms/camera")
    huge = build.build_egodex(raw / "egodex", ep, index=3)
    with h5py.File(huge, "a") as h5:  # declared, never written: a tiny file that claims 128 GB
        del h5["transforms/camera"]
        h5.create_dataset("transforms/camera", shape=(10**9, 4, 4), dtype="f8", chunks=(1024, 4, 4))
    build.build_egoverse_zarr(raw / "egoverse", ep, name="episode_0001")
    shutil.rmtree(build.build_egoverse_zarr(raw / "egoverse", ep, name="episode_0002") / "obs_head_pose")
    claims = build.build_egoverse_zarr(raw / "egoverse", ep, name="episode_0003")
    group = zarr.open_group(str(claims), mode="a")
    del group["obs_head_pose"]
    group.create_array("obs_head_pose", shape=(10**9, 7), dtype="f8", chunks=(4096, 7))
    return {
        "synthetic": {"enabled": False},
        "broken": {"adapter": "folder", "enabled": True, "path": str(broken), "speed_factor": 1.0},
        "unusable": {"adapter": "folder", "enabled": True, "path": str(unusable), "speed_factor": 1.0},
        "names": {"adapter": "folder", "enabled": True, "path": str(raw / "names"), "speed_factor": 1.0},
        "egodex": {"enabled": True, "path": str(raw / "egodex")},
        "egoverse": {"enabled": True, "path": str(raw / "egoverse")},
    }


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_inputs")
    repo = copy_repo(root / "repo")
    sources = _build_sources(root / "raw")
    (repo / "bad.yaml").write_text(yaml.safe_dump({"sources": sources, "robots": {"use": ["viperx"]}}))
    result = snakemake(repo, *PROFILE, check=False)
    return repo, root, result


def _failures(repo) -> list[dict[str, str]]:
    return json.loads((repo / "data" / "failures.json").read_text())


@pytest.mark.slow
def test_each_bad_file_fails_its_own_job_with_one_line_naming_it(run):
    repo, _, result = run
    assert result.returncode != 0
    failures = _failures(repo)
    for (source, episode), pattern in EXPECTED_FAILURES.items():
        hits = [f for f in failures if f["log"].startswith(f"logs/ingest/{source}/{episode}")]
        assert len(hits) == 1, (source, episode, failures)
        assert "\n" not in hits[0]["error"]
        assert re.search(pattern, hits[0]["error"]), hits[0]["error"]
    assert len(failures) == len(EXPECTED_FAILURES), failures  # nothing else failed
    assert "failed job(s)" in result.stdout


@pytest.mark.slow
def test_every_job_that_does_not_depend_on_a_bad_file_finishes(run):
    repo, _, _ = run
    data = repo / "data"
    # Sources with a bad episode: their good episodes went all the way to the composite;
    # only the per-dataset jobs, which need every episode, did not run.
    assert len(list((data / "robot/egodex").glob("basic_pick_place--0*/viperx/composite.mp4"))) == 1
    assert (data / "robot/egoverse/episode_0001/viperx/composite.mp4").is_file()
    for source in ("broken", "egodex", "egoverse"):
        assert not (data / "curate" / source / "viperx/report.json").exists()
        assert not (data / "export" / source).exists()
    # Sources without one: exported.
    for source in ("unusable", "names"):
        info = json.loads((data / "export" / source / "viperx/meta/info.json").read_text())
        assert info["total_frames"] > 0


@pytest.mark.slow
def test_unusable_data_becomes_a_curation_reason(run):
    repo, _, _ = run
    table = pq.read_table(repo / "data/curate/unusable/viperx/frames.parquet").to_pylist()
    by_episode = {e: [r for r in table if r["episode"] == e] for e in UNUSABLE}
    assert {e: len(rows) for e, rows in by_episode.items()} == {
        "good": 15,
        "nan-keypoints": 15,
        "inf-keypoints": 15,
        "one-frame": 1,
        "two-frames": 2,
        "unreachable": 15,
    }
    assert all(r["valid"] for r in by_episode["good"])
    assert not any(r["valid"] for r in by_episode["unreachable"])
    assert all("ik_error" in r["reasons"] for r in by_episode["unreachable"])
    for name in ("nan-keypoints", "inf-keypoints"):  # non-finite rows are missed detections, interpolated
        gripper = pq.read_table(repo / f"data/action/unusable/{name}/gripper.parquet").to_pydict()
        assert gripper["detected"][3:6] == [False] * 3 and all(gripper["valid"])
        assert np.isfinite(np.asarray(gripper["position"], float)).all()
    report = json.loads((repo / "data/curate/unusable/viperx/report.json").read_text())
    assert report["episodes"]["total"] == len(UNUSABLE)


@pytest.mark.slow
def test_nothing_half_written_remains(run):
    repo, _, _ = run
    assert sorted((repo / "data").rglob(".*.tmp-*")) == []
    for (source, episode), _ in EXPECTED_FAILURES.items():
        assert not list((repo / "data" / "episodes" / source).glob(f"{episode}*")), (source, episode)


@pytest.mark.slow
def test_file_names_with_shell_syntax_are_safe_ids_and_nothing_runs(run):
    repo, root, _ = run
    ids = sorted(p.name for p in (repo / "data/episodes/names").iterdir())
    assert len(ids) == len(SHELL_NAMES)
    assert all(re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", i) for i in ids), ids
    for where in (repo, root, repo.parent):
        assert not list(where.rglob("pwned*")), where


def _vlm_run(repo, endpoint: str, **settings):
    overlay = yaml.safe_load((repo / "bad.yaml").read_text())
    overlay["vlm"] = {"endpoint": endpoint, "timeout_s": 0.5, "max_retries": 1, "backoff_s": 0.01, **settings}
    overlay["curation"] = {"l3": {"enabled": True}}
    (repo / "bad.yaml").write_text(yaml.safe_dump(overlay))
    return snakemake(repo, "data/curate/unusable/viperx/report.json", *PROFILE, check=False)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["down", "slow", "garbage"])
def test_vlm_endpoint_down_slow_or_garbage_fails_the_audits_with_one_line(run, mode):
    repo, _, _ = run
    server = None
    if mode == "down":
        endpoint = "http://127.0.0.1:9/v1"  # the discard port: nothing listens
    else:
        step = ("slow", 2.0, '{"consistent": true, "confidence": 0.9}') if mode == "slow" else ("garbage",)
        server = serve_script(Script([step] * 20))
        endpoint = f"http://127.0.0.1:{server.server_port}/v1"
    try:
        result = _vlm_run(repo, endpoint)
    finally:
        if server:
            server.shutdown()
    assert result.returncode != 0
    audits = [f for f in _failures(repo) if f["log"].startswith("logs/audit/unusable/")]
    assert len(audits) == len(UNUSABLE)
    assert all(f["error"].startswith(f"VLM {endpoint}") and "\n" not in f["error"] for f in audits), audits
    # The dataset job depends on the audits and did not run again; the rest stayed done.
    assert json.loads((repo / "data/curate/unusable/viperx/report.json").read_text())["episodes"]["total"] == 6


def _mount_tmpfs(where, size: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    return (
        subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
        ).returncode
        == 0
    )


@pytest.mark.slow
def test_a_write_that_fails_for_want_of_space_is_one_line_and_leaves_nothing(run):
    repo, _, _ = run
    overlay = yaml.safe_load((repo / "bad.yaml").read_text())
    overlay.pop("vlm", None)
    overlay.pop("curation", None)
    (repo / "bad.yaml").write_text(yaml.safe_dump(overlay))
    target = repo / "data/robot/unusable/good/viperx"
    saved = {p.name: p.read_bytes() for p in target.iterdir()}
    if not _mount_tmpfs(target, "12k"):  # a full disk: 12 kB where the render writes ~30 kB
        pytest.skip("cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN) to simulate a full disk")
    try:
        (target / "base.json").write_bytes(saved["base.json"])
        result = snakemake(
            repo, str(target.relative_to(repo) / "composite.mp4"), "--forcerun", "render_episode", *PROFILE, check=False
        )
        left = sorted(p.name for p in target.iterdir())
    finally:
        subprocess.run(["umount", str(target)], check=True)
    assert result.returncode != 0
    render = [f for f in _failures(repo) if f["log"] == "logs/render/unusable/good/viperx.log"]
    assert len(render) == 1 and "No space left on device" in render[0]["error"], render
    assert "data/robot/unusable/good/viperx" in render[0]["error"]
    assert left == ["base.json"]  # no partial video, table or temporary
