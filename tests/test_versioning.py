"""Data versioning end to end: Snakemake records carried by DVC, metrics, remotes,
threshold experiments, DVC-tracked raw sources (docs/versioning.md)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from ego2robot.versioning import metrics, records
from tests.helpers import SMALL_SYNTHETIC, copy_repo, dvc, edit_param, git, jobs_run, set_params, snakemake

PROFILE = ("--workflow-profile", "workflow/profiles/default")
DATASET = "source=synthetic, morphology=arx_l5"
CURATION_AND_EXPORT = {
    ("curate_dataset", DATASET),
    ("export_dataset", DATASET),
    ("manifests", ""),
    ("report_dataset", DATASET),
}


# -- records: units ---------------------------------------------------------------------------


@pytest.mark.parametrize("name_max", [255, 16])
def test_record_keys_round_trip_snakemakes_layout(name_max):
    path = "data/robot/synthetic/right-000/arx_l5/composite.mp4"
    key = records.encode_key(path, name_max)
    assert records.decode_key(key) == path
    assert all(len(part) <= name_max for part in key.parts)
    if name_max == 16:
        assert len(key.parts) > 1 and all(p.startswith("@") for p in key.parts[:-1])


def test_snakemakes_own_record_path_matches():
    from snakemake.persistence.file import FilePersistence

    probe = object.__new__(FilePersistence)
    probe._max_len = 40
    path = "data/curate/synthetic/arx_l5/report.json"
    assert Path(probe._record_path("meta", path)) == Path("meta") / records.encode_key(path, 40)


def _workspace(tmp_path: Path) -> Path:
    root = tmp_path / "ws"
    (root / "data/curate/s/m").mkdir(parents=True)
    (root / "data/episodes/s/e").mkdir(parents=True)
    (root / "data/curate/s/m/report.json").write_text("{}")
    (root / "data/episodes/s/e/episode.json").write_text("{}")
    meta = root / records.METADATA_DIR
    for output, rule in (("data/curate/s/m/report.json", "curate"), ("data/episodes/s/e", "ingest")):
        target = meta / records.encode_key(output)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps({"rule": rule, "params": ["p"], "incomplete": False}))
    return root


def test_export_then_import_restores_missing_records_with_one_mtime(tmp_path):
    root = _workspace(tmp_path)
    assert records.export_records("data/curate", root) == 1
    assert records.export_records("data/episodes", root) == 1
    exported = json.loads((root / "data/curate" / records.RECORDS_FILE).read_text())
    assert (
        list(exported) == ["data/curate/s/m/report.json"]
        and exported["data/curate/s/m/report.json"]["rule"] == "curate"
    )

    # A fresh clone: no .snakemake at all, files restored with arbitrary mtimes.
    clone = tmp_path / "clone"
    subprocess.run(["cp", "-a", str(root), str(clone)], check=True)
    subprocess.run(["rm", "-rf", str(clone / ".snakemake")], check=True)
    os.utime(clone / "data/episodes/s/e/episode.json", (2e9, 2e9))
    assert records.import_records(["data/episodes", "data/curate"], clone, now=1.9e9) == 2
    meta = clone / records.METADATA_DIR
    assert json.loads((meta / records.encode_key("data/curate/s/m/report.json")).read_text())["rule"] == "curate"
    assert (clone / "data/curate/s/m/report.json").stat().st_mtime == 1.9e9
    assert (clone / "data/episodes/s/e/.snakemake_timestamp").stat().st_mtime == 1.9e9
    # Already imported (same records file): nothing is walked or touched again.
    assert records.import_records(["data/episodes", "data/curate"], clone, now=1.95e9) == 0
    assert (clone / "data/curate/s/m/report.json").stat().st_mtime == 1.9e9


def test_import_leaves_existing_records_alone(tmp_path):
    root = _workspace(tmp_path)
    records.export_records("data/curate", root)
    (root / records.IMPORTED_DIR).rename(tmp_path / "forget")  # as if never imported
    before = (root / "data/curate/s/m/report.json").stat().st_mtime
    assert records.import_records(["data/curate"], root, now=1.9e9) == 0
    assert (root / "data/curate/s/m/report.json").stat().st_mtime == before


def test_stage_out_dirs_read_dvc_yaml():
    stages = records.stage_out_dirs(Path(__file__).resolve().parent.parent / "dvc.yaml")
    assert stages["curate"] == ["data/curate"] and stages["ingest"] == ["data/episodes"]


# -- metrics: units ---------------------------------------------------------------------------


def _report(*episodes):
    per = {
        f"e{i}": {
            "kept": not r and x <= 0.3,
            "reasons": r,
            "frames": 10,
            "valid_frames": v,
            "invalid_ratio": x,
            "l3": "unaudited",
        }
        for i, (x, v, r) in enumerate(episodes)
    }
    kept = [e for e in per.values() if e["kept"]]
    return {
        "episodes": {"total": len(per), "kept": len(kept), "removed_by_reason": {}},
        "frames": {
            "total": 10 * len(per),
            "kept": sum(e["valid_frames"] for e in kept),
            "removed_by_level": {},
            "by_reason": {},
        },
        "per_episode": per,
    }


def test_kept_vs_threshold_is_monotone_and_ignores_other_reasons():
    reports = {("s", "m"): _report((0.1, 9, []), (0.5, 5, ["invalid_ratio"]), (0.0, 10, ["no_robot"]))}
    rows = metrics.kept_vs_threshold(reports, grid=(0.0, 0.1, 0.4, 0.5, 1.0))
    assert [r["kept_episodes"] for r in rows] == [0, 1, 1, 2, 2]
    assert [r["kept_frames"] for r in rows] == [0, 9, 9, 14, 14]
    tree = metrics.curate_metrics(reports)
    assert tree["s"]["m"]["episodes"]["kept"] == 1 and tree["s"]["m"]["yield"]["episodes"] == pytest.approx(
        1 / 3, abs=1e-4
    )


def test_export_and_robot_metrics():
    assert metrics.export_metrics({("s", "m"): {"fps": 30, "total_frames": 108000, "total_episodes": 4}}) == {
        "s": {"m": {"episodes": 4, "frames": 108000, "hours": 1.0}}
    }
    bases = [
        {"source": "s", "morphology": "m", "feasible": True, "arms": {"right": {"fr": 1.0}}},
        {"source": "s", "morphology": "m", "feasible": False, "arms": {"right": {"feasible": False}}},
    ]
    assert metrics.robot_metrics(bases) == {
        "s": {"m": {"episodes": 2, "feasible": 1, "feasible_share": 0.5, "arm_fr_mean": 0.5}}
    }


# -- end to end -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def reproduced(reproduced_repo, tmp_path_factory):
    """A copy of the small configuration run with ``dvc repro`` and committed (dvc.lock,
    metrics): the session's ``reproduced_repo``."""
    return reproduced_repo.copy_to(tmp_path_factory.mktemp("versioning") / "repo")


@pytest.mark.slow
def test_stages_write_metrics_and_records(reproduced):
    curate = json.loads((reproduced / "metrics/curate.json").read_text())
    counts = curate["synthetic"]["arx_l5"]
    assert counts["episodes"]["total"] == 1 and 0 <= counts["frames"]["kept"] <= counts["frames"]["total"]
    exported = json.loads((reproduced / "metrics/export.json").read_text())["synthetic"]["arx_l5"]
    assert exported["episodes"] == counts["episodes"]["kept"] and exported["hours"] >= 0
    visual = json.loads((reproduced / "metrics/visual.json").read_text())["synthetic"]
    assert 0 < visual["mask_iou_median"] <= 1 and visual["inpaint_psnr_median"] > 10
    assert json.loads((reproduced / "metrics/robot.json").read_text())["synthetic"]["arx_l5"]["episodes"] == 1
    assert json.loads((reproduced / "metrics/ingest.json").read_text())["synthetic"]["episodes"] == 1
    rows = (reproduced / "metrics/plots/curate_kept_vs_max_invalid_ratio.csv").read_text().splitlines()
    assert rows[0] == "max_invalid_ratio,kept_episodes,kept_frames" and len(rows) == 1 + len(metrics.THRESHOLD_GRID)
    shown = dvc(reproduced, "metrics", "show", "--json").stdout
    assert "kept" in shown and "mask_iou_median" in shown
    # Cached by link, not copied: the video in the workspace is the cache's file.
    assert (reproduced / "data/robot/synthetic/right-000/arx_l5/composite.mp4").stat().st_nlink >= 2
    for stage, dirs in records.stage_out_dirs(reproduced / "dvc.yaml").items():
        for folder in dirs:
            exported_records = json.loads((reproduced / folder / records.RECORDS_FILE).read_text())
            assert exported_records and all(path.startswith(folder + "/") for path in exported_records), stage


@pytest.mark.slow
def test_push_fresh_clone_pull_has_nothing_to_do(reproduced, tmp_path):
    remote = tmp_path / "remote"
    dvc(reproduced, "remote", "add", "-f", "-d", "local", str(remote))
    dvc(reproduced, "push")
    git(reproduced, "commit", "-qam", "remote")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(reproduced), str(clone)], check=True)
    dvc(clone, "pull")
    assert (clone / "data/export/synthetic/arx_l5/meta/info.json").is_file()

    status = dvc(clone, "repro")
    assert "Running stage" not in status.stdout
    start = time.time()
    run = snakemake(clone, "--cores", "2", *PROFILE)
    assert "Nothing to be done" in run.stdout + run.stderr and jobs_run(clone, start) == set()

    # The records came along: a threshold edit in the clone reruns exactly its jobs.
    edit_param(clone, "curation.l1.max_robot_mask_fraction", 0.04)
    start = time.time()
    snakemake(clone, "--cores", "2", *PROFILE)
    assert jobs_run(clone, start) == CURATION_AND_EXPORT


def _exp_metrics(repo: Path) -> dict[str, dict]:
    """{experiment name: {"params": …, "kept": kept episodes}} from ``dvc exp show --json``."""
    out = {}
    for commit in json.loads(dvc(repo, "exp", "show", "--json").stdout):
        for exp in commit.get("experiments") or []:
            for rev in exp.get("revs", []):
                data = rev.get("data") or {}
                params = data["params"]["params.yaml"]["data"]
                curated = data["metrics"]["metrics/curate.json"]["data"]["synthetic"]["arx_l5"]
                out[rev.get("name") or exp.get("name")] = {
                    "ratio": params["curation"]["l2"]["max_invalid_ratio"],
                    "kept": curated["episodes"]["kept"],
                    "frames": curated["frames"]["kept"],
                }
    return out


@pytest.mark.slow
def test_threshold_sweep_in_the_queue(reproduced):
    # Each experiment reproduces up to the stage the sweep reads (curate: metrics/curate.json);
    # DVC still checks every stage before it, which must not run (asserted below). Export,
    # manifests and report, after it, would add three stage runs to each experiment.
    for value in (0.0, 1.0):
        setting = f"curation.l2.max_invalid_ratio={value}"
        dvc(reproduced, "exp", "run", "--queue", "curate", "-S", setting, "-n", f"ratio-{value}")
    dvc(reproduced, "queue", "start", "-j", "1")
    deadline = time.time() + 1500
    while time.time() < deadline:
        status = dvc(reproduced, "queue", "status").stdout
        if "Queued" not in status and "Running" not in status:
            break
        time.sleep(5)
    assert "Success" in status and "Failed" not in status, (
        status + dvc(reproduced, "queue", "logs", "ratio-0.0", check=False).stdout
    )
    shown = _exp_metrics(reproduced)
    strict, loose = shown["ratio-0.0"], shown["ratio-1.0"]
    assert (strict["ratio"], loose["ratio"]) == (0.0, 1.0)
    assert loose["kept"] >= strict["kept"] and loose["frames"] >= strict["frames"]
    # Exactly what the baseline's kept-vs-threshold curve predicts for each value.
    curve = {
        float(row.split(",")[0]): (int(row.split(",")[1]), int(row.split(",")[2]))
        for row in (reproduced / "metrics/plots/curate_kept_vs_max_invalid_ratio.csv").read_text().splitlines()[1:]
    }
    assert (strict["kept"], strict["frames"]) == curve[0.0] and (loose["kept"], loose["frames"]) == curve[1.0]
    # Only the stages the threshold reaches ran in each experiment's workspace.
    for name in ("ratio-0.0", "ratio-1.0"):
        logs = dvc(reproduced, "queue", "logs", name).stdout
        assert "Running stage 'curate'" in logs, logs
        assert not [s for s in ("ingest", "action", "reach", "visual", "robot") if f"Running stage '{s}'" in logs], logs
    table = dvc(reproduced, "exp", "show", "--md").stdout
    assert "ratio-0.0" in table and "ratio-1.0" in table and "kept" in table


def _folder_source(repo: Path) -> None:
    from ego2robot import config
    from ego2robot.sources import synthetic
    from tests.dataset_builders import build_folder_episode

    cfg = {**config.load_params()["sources"]["synthetic"], **SMALL_SYNTHETIC}
    for name in ("right-000",):
        ep = synthetic.generate(cfg, "synthetic", name)
        for copy in ("ep-a", "ep-b"):
            build_folder_episode(repo / "data/raw/mine", copy, ep)


@pytest.mark.slow
def test_a_changed_raw_file_reruns_only_its_episode(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    _folder_source(repo)
    set_params(
        repo,
        {
            "sources": {
                "synthetic": {"enabled": False},
                "mine": {"adapter": "folder", "enabled": True, "path": "data/raw/mine", "speed_factor": 1.0},
            },
            "robots": {"use": "arx1"},
        },
    )
    dvc(repo, "add", "data/raw/mine")
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "raw source")
    # Up to the export stage, which the second run's check reaches: manifests and report,
    # after it, hold no per-episode job (nothing of ep-a's could rerun there).
    dvc(repo, "repro", "export")
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "reproduced")

    meta = repo / "data/raw/mine/ep-b/episode.json"
    data = json.loads(meta.read_text())
    data["instruction"] = "pick up the cube, then put it down again"
    meta.unlink()  # DVC may have linked it to its cache: write a new file, not through the link
    meta.write_text(json.dumps(data))
    assert "data/raw/mine" in dvc(repo, "status").stdout
    start = time.time()
    dvc(repo, "repro", "export")
    ran = jobs_run(repo, start)
    assert ("ingest_episode", "source=mine, episode=ep-b") in ran
    assert not [job for job in ran if "ep-a" in job[1]], ran
    assert {rule for rule, _ in ran} >= {"ingest_episode", "action_episode", "curate_dataset", "export_dataset"}
