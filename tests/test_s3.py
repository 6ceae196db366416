"""The workflow and DVC on an S3 bucket, against a real S3 server on loopback (moto's standalone
server, ``ego2robot/evaluation/s3_server.py``; docs/storage.md).

One server for the module. The workflow tests run the small configuration of the DVC tests
(``REPRODUCED_CONFIG``: ``SMALL_SYNTHETIC``, one arx_l5) with ``--workflow-profile workflow/profiles/s3`` and compare
what the bucket holds with the outputs of the shared ``reproduced_repo`` (the same
configuration run locally), so no second local run is made. Credentials and the endpoint come
from the environment only (``Server.env``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from ego2robot.evaluation import s3_server
from ego2robot.evaluation.workspace import workflow_env
from tests.helpers import BIN, PROFILE, REPRODUCED_CONFIG, assert_same_outputs, copy_repo, git, set_params, snakemake

pytestmark = pytest.mark.skipif(s3_server.missing() is not None, reason=s3_server.missing() or "")

BUCKET = "ego2robot-test"
# What a local run's data/ holds besides the workflow's outputs: DVC's and the records' files
# (the reproduced repository ran through `dvc repro`), the run's failures list.
NOT_OUTPUTS = {".gitignore", ".snakemake-records.json", "failures.json"}
# Where the DVC-tracked plug-in lives that `make kubernetes-plugin` installs (not in .venv: its
# import costs every Snakemake start ~0.4 s, docs/storage.md).
KUBERNETES_PLUGIN = BIN.parent / "kubernetes-plugin"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    started = s3_server.start(tmp_path_factory.mktemp("s3-server"), bucket=BUCKET)
    yield started
    s3_server.stop(started)


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    """A copy of the repository in the reproduced repository's configuration."""
    repo = copy_repo(tmp_path_factory.mktemp("s3-repo") / "repo")
    set_params(repo, REPRODUCED_CONFIG)  # the reproduced repository's: its run is the reference
    git(repo, "commit", "-qam", "small config")
    return repo


def s3_args(prefix: str, cores: str = "2") -> tuple[str, ...]:
    return ("--cores", cores, "--workflow-profile", "workflow/profiles/s3", "--default-storage-prefix", prefix)


def _output(result: subprocess.CompletedProcess) -> str:
    return result.stdout + result.stderr


def _lines_naming(result: subprocess.CompletedProcess, query: str) -> list[str]:
    return [line for line in _output(result).splitlines() if line.startswith(f"storage {query}")]


def _data_files(root: Path) -> set[str]:
    """Files under ``root/data`` that a run wrote (not the tracked ``data/raw`` files, not DVC's)."""
    return {
        str(p.relative_to(root))
        for p in (root / "data").rglob("*")
        if p.is_file() and p.relative_to(root).parts[1] != "raw" and p.name not in NOT_OUTPUTS
    }


def test_bad_credentials_stop_the_run_in_one_line_naming_the_bucket(server, repo):
    query = f"s3://{BUCKET}/faults"
    for wrong in ({"AWS_SECRET_ACCESS_KEY": "not-the-secret"}, {"AWS_ACCESS_KEY_ID": "AKIANOSUCHKEY0000000"}):
        result = snakemake(repo, "-n", *s3_args(query), env={**server.env, **wrong}, check=False)
        assert result.returncode != 0
        lines = _lines_naming(result, query)
        assert len(lines) == 1 and "the credentials were refused" in lines[0], _output(result)[-3000:]


def test_a_missing_bucket_stops_the_run_in_one_line_and_is_not_created(server, repo):
    query = "s3://no-such-bucket/run"
    result = snakemake(repo, *s3_args(query, cores="1"), env=server.env, check=False)
    assert result.returncode != 0
    lines = _lines_naming(result, query)
    assert len(lines) == 1 and "bucket 'no-such-bucket' does not exist" in lines[0], _output(result)[-3000:]
    assert [b["Name"] for b in server.client().list_buckets()["Buckets"]] == [BUCKET]


@pytest.mark.slow
def test_a_run_cut_mid_upload_reruns_to_the_local_runs_outputs_all_in_the_bucket(server, repo, request, tmp_path):
    prefix = "run"
    query = f"s3://{BUCKET}/{prefix}"
    # The server goes away when the ingest job's episode folder is half uploaded: its first
    # file is in the bucket, the second request never reaches the server.
    server.relay.cut_on(rf"PUT /{BUCKET}/{prefix}/data/episodes/", count=2)
    start = time.monotonic()
    # (the ingest target alone, two attempts per request instead of the profile's five: the same
    # failure, sooner)
    cut = snakemake(repo, "ingest", *s3_args(query), "--storage-s3-retries", "2", env=server.env, check=False)
    cut_s = time.monotonic() - start
    assert cut.returncode != 0 and not server.relay.running
    half = server.objects(f"{prefix}/data/episodes/")
    assert len(half) == 1, half
    lines = _lines_naming(cut, f"{query}/data/episodes/synthetic/right-000")
    assert len(lines) == 1 and "upload failed (EndpointConnectionError" in lines[0], _output(cut)[-3000:]
    # Snakemake drops the job's "incomplete" mark with the error; the project's upload journal
    # remembers the cut folder.
    journal = [p.read_text().strip() for p in (repo / ".snakemake/ego2robot-uploads").iterdir()]
    assert f"{query}/data/episodes/synthetic/right-000" in journal

    # The server is back: the rerun redoes the cut job and everything after it.
    server.relay.start()
    server.mark()
    start = time.monotonic()
    rerun = snakemake(repo, *s3_args(query), env=server.env)
    rerun_s = time.monotonic() - start
    assert f"storage {query}/data/episodes/synthetic/right-000: its upload was cut off" in _output(rerun)
    requests, up, down = server.requests(), server.relay.bytes_up, server.relay.bytes_down
    again = snakemake(repo, "-n", *s3_args(query), env=server.env)
    assert "Nothing to be done" in _output(again)
    print(
        f"S3 run: cut after {cut_s:.1f} s, rerun {rerun_s:.1f} s, {len(requests)} requests, "
        f"{up / 1e6:.2f} MB up, {down / 1e6:.2f} MB down"
    )

    # Nothing under data/ (the local copies are under .snakemake/storage/), all in the bucket,
    # equal to the local run's outputs, and no object a complete run would not write.
    assert _data_files(repo) == set()
    bucket = tmp_path / "bucket"
    server.download(prefix, bucket)
    local = request.getfixturevalue("reproduced_repo").pristine
    assert _data_files(bucket) == _data_files(local)
    assert_same_outputs(bucket, local)  # every table, JSON file and video of the bucket equal in the local run
    manifest = (bucket / "data/manifests/ego1_robot1.json").read_text()
    assert '"data/export/synthetic/arx_l5"' in manifest and ".snakemake" not in manifest


def _dvc(repo: Path, env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [str(BIN / "dvc"), *args], cwd=repo, env={**workflow_env(), **env}, capture_output=True, text=True
    )
    assert result.returncode == 0, f"dvc {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}"
    return result


@pytest.mark.slow
def test_dvc_push_to_s3_then_a_fresh_clone_pulls_and_nothing_reruns(server, reproduced_repo, tmp_path):
    source = reproduced_repo.copy_to(tmp_path / "repo")
    _dvc(source, server.env, "remote", "add", "-f", "-d", "team", f"s3://{BUCKET}/dvc")
    _dvc(source, server.env, "remote", "modify", "team", "endpointurl", server.endpoint)
    _dvc(source, server.env, "push")
    git(source, "commit", "-qam", "S3 remote")
    stored = server.objects("dvc/")
    assert stored and all(key.startswith("dvc/files/md5/") for key in stored)
    # Refused credentials: DVC's own error is one line that names no bucket; `ego2robot
    # check-storage --dvc` names it.
    bad = {**workflow_env(), **server.env, "AWS_SECRET_ACCESS_KEY": "not-the-secret"}
    push = subprocess.run([str(BIN / "dvc"), "push"], cwd=source, env=bad, capture_output=True, text=True)
    dvc_errors = [line for line in push.stderr.splitlines() if line.startswith("ERROR")]
    assert push.returncode != 0 and len(dvc_errors) == 1 and ("403" in dvc_errors[0] or "Signature" in dvc_errors[0])
    assert BUCKET not in dvc_errors[0]
    check = subprocess.run(
        [str(BIN / "ego2robot"), "check-storage", "--dvc"], cwd=source, env=bad, capture_output=True, text=True
    )
    errors = [line for line in check.stderr.splitlines() if line.startswith("ERROR ")]
    assert check.returncode == 1 and len(errors) == 1, check.stderr
    assert errors[0].startswith(f"ERROR storage s3://{BUCKET}/dvc: the credentials were refused"), errors

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(source), str(clone)], check=True)
    _dvc(clone, server.env, "pull")
    assert (clone / "data/export/synthetic/arx_l5/meta/info.json").is_file()
    assert "Running stage" not in _dvc(clone, server.env, "repro").stdout
    run = snakemake(clone, *PROFILE)
    assert "Nothing to be done" in _output(run)


def test_kubernetes_profile_dry_run_plans_every_job_with_s3_storage(server, repo):
    if not (KUBERNETES_PLUGIN / "snakemake_executor_plugin_kubernetes").is_dir():
        pytest.skip(f"no {KUBERNETES_PLUGIN}: run `make kubernetes-plugin`")
    query = f"s3://{BUCKET}/kubernetes"
    env = {
        **server.env,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(KUBERNETES_PLUGIN), os.environ.get("PYTHONPATH")])),
    }
    result = snakemake(
        repo, "-n", "--profile", "workflow/profiles/kubernetes", "--default-storage-prefix", query, env=env
    )
    out = _output(result)
    assert "render_episode" in out and "export_dataset" in out and f"{query}/data/export/synthetic/arx_l5" in out
    assert "This was a dry-run" in out


@pytest.mark.slow
def test_a_raw_folder_source_is_read_from_the_bucket(server, reproduced_repo, tmp_path):
    """A folder source inside the tree (``data/raw/…``): its episode files are objects at their
    paths under the prefix, and the ingest job reads the copies Snakemake retrieves."""
    repo = copy_repo(tmp_path / "repo")
    raw = repo / "data/raw/recorded/ep1"
    shutil.copytree(reproduced_repo.pristine / "data/episodes/synthetic/right-000", raw)
    overlay = {"synthetic": {"enabled": False}}
    overlay["recorded"] = {"adapter": "folder", "path": "data/raw/recorded", "enabled": True, "speed_factor": 1.0}
    set_params(repo, {"sources": overlay, "robots": {"use": "arx1"}})
    prefix = "raw"
    client = server.client()
    for path in sorted(raw.rglob("*")):
        if path.is_file():
            client.upload_file(str(path), BUCKET, f"{prefix}/{path.relative_to(repo)}")
    result = snakemake(repo, "ingest", *s3_args(f"s3://{BUCKET}/{prefix}"), env=server.env)
    assert f"Retrieving from storage: s3://{BUCKET}/{prefix}/data/raw/recorded/ep1/rgb.mp4" in _output(result)

    local = snakemake(repo, "ingest", *PROFILE)
    assert local.returncode == 0
    bucket = tmp_path / "bucket"
    server.download(prefix, bucket)
    names = sorted(p.relative_to(bucket) for p in (bucket / "data/episodes").rglob("*") if p.is_file())
    assert names and names == sorted(p.relative_to(repo) for p in (repo / "data/episodes").rglob("*") if p.is_file())
    for name in names:
        if name.suffix in (".json", ".parquet", ".npz"):
            assert (bucket / name).read_bytes() == (repo / name).read_bytes(), name


# -- ego2robot.storage without a server ---------------------------------------------------------

SNAKEMAKE_UPLOAD_ERROR = """WorkflowError:
Failed to store output in storage s3://b/run/data/reach/arx_l5/reach_map.npz
EndpointConnectionError: Could not connect to the endpoint URL: "http://127.0.0.1:1/b"
"""


def test_a_failed_transfer_becomes_one_line_naming_the_object():
    from ego2robot.storage import transfer_failures

    download = SNAKEMAKE_UPLOAD_ERROR.replace("store output in storage", "retrieve storage object from")
    assert transfer_failures(SNAKEMAKE_UPLOAD_ERROR + SNAKEMAKE_UPLOAD_ERROR) == [
        's3://b/run/data/reach/arx_l5/reach_map.npz: upload failed (EndpointConnectionError: Could not connect to the endpoint URL: "http://127.0.0.1:1/b")'
    ]
    assert transfer_failures(download)[0].startswith("s3://b/run/data/reach/arx_l5/reach_map.npz: download failed (")
    assert transfer_failures("Nothing to be done.") == []


def test_local_copies_map_back_to_workflow_paths(monkeypatch):
    from ego2robot import storage

    monkeypatch.setenv(storage.ROOT_ENV, ".snakemake/storage/s3/b/run")
    assert (
        storage.workflow_path(".snakemake/storage/s3/b/run/data/export/synthetic/panda")
        == "data/export/synthetic/panda"
    )
    assert storage.workflow_path("data/export/synthetic/panda") == "data/export/synthetic/panda"
    monkeypatch.delenv(storage.ROOT_ENV)
    assert storage.workflow_path(".snakemake/storage/s3/b/run/data/x") == ".snakemake/storage/s3/b/run/data/x"
    assert storage.split_query("s3://bucket/a/b/") == ("bucket", "a/b")


def test_dry_runs_are_told_from_the_command_line():
    from ego2robot.storage import is_dry_run

    assert is_dry_run(["snakemake", "-n", "--cores", "2"]) and is_dry_run(["snakemake", "-np"])
    assert is_dry_run(["snakemake", "--dry-run"])
    assert not is_dry_run(["snakemake", "--cores", "2", "--workflow-profile", "workflow/profiles/s3"])


class _ListingClient:
    """The two calls remove_cut_uploads makes, on a dict of keys per bucket."""

    def __init__(self, keys: dict[str, set[str]]) -> None:
        self.keys, self.deleted = keys, []

    def get_paginator(self, name):
        assert name == "list_objects_v2"
        client = self

        class Pages:
            def paginate(self, Bucket, Prefix):
                yield {"Contents": [{"Key": k} for k in sorted(client.keys[Bucket]) if k.startswith(Prefix)]}

        return Pages()

    def delete_objects(self, Bucket, Delete):
        self.deleted += [(Bucket, o["Key"]) for o in Delete["Objects"]]


def test_cut_uploads_of_this_prefix_are_removed_whole_and_others_left(tmp_path):
    from ego2robot import storage

    journal = tmp_path / "journal"
    journal.mkdir()
    queries = ["s3://b/run/data/episodes/s/e1", "s3://b/run/data/reach/m/map.npz", "s3://b/other/data/x"]
    for k, query in enumerate(queries):
        (journal / f"entry{k}").write_text(query + "\n")
    keys = {"run/data/episodes/s/e1/rgb.mp4", "run/data/episodes/s/e10/rgb.mp4", "run/data/reach/m/map.npz"}
    client = _ListingClient({"b": keys | {"other/data/x"}})
    assert [q for _, q in storage.cut_uploads("s3://b/run", journal)] == queries[:2]
    said = storage.remove_cut_uploads(client, "s3://b/run", journal)
    # the folder's objects (not its sibling e10) and the file; both entries, not the other prefix's
    assert client.deleted == [("b", "run/data/episodes/s/e1/rgb.mp4"), ("b", "run/data/reach/m/map.npz")]
    assert len(said) == 2 and sorted(p.name for p in journal.iterdir()) == ["entry2"]
