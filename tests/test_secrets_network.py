"""API keys come only from the environment and never reach logs, reports or exported
metadata; without a VLM endpoint no process of the run opens a network connection."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ego2robot.errors import InputError
from ego2robot.io.safe_pickle import load_pickled_npy
from tests.helpers import SMALL_SYNTHETIC, copy_repo, network_blocked_env, set_params, snakemake
from tests.vlm_server import Script, serve_script

SECRET = "sk-e2r-test-0123456789abcdef"
SMALL = {"sources": {"synthetic": SMALL_SYNTHETIC}, "robots": {"use": ["viperx"]}}


def _everything_written(repo) -> list:
    out = []
    for folder in ("data", "logs", ".snakemake"):
        out += [p for p in (repo / folder).rglob("*") if p.is_file()]
    return out


@pytest.mark.slow
def test_without_an_endpoint_no_process_opens_a_connection(finished_run):
    """The shared finished run (no VLM endpoint) ran with every inet connection refused and
    logged (tests.helpers.network_blocked_env): it finished, and nothing tried to connect."""
    assert (finished_run.repo / "data/manifests/ego1_robot1.json").is_file()
    assert finished_run.connections == ""


def test_the_network_recorder_records_and_refuses_a_connection(tmp_path):
    """The recorder the check above relies on: an inet connection attempt in a process
    started with its environment is logged and refused."""
    env, attempts = network_blocked_env(tmp_path)
    probe = "import socket\ntry:\n    socket.create_connection(('127.0.0.1', 9), timeout=1)\nexcept OSError as e:\n    print(e)"
    out = subprocess.run(
        [sys.executable, "-c", probe], env={**os.environ, **env}, capture_output=True, text=True, check=True
    ).stdout
    assert "network blocked by the test" in out
    assert "127.0.0.1" in attempts.read_text()


@pytest.mark.slow
def test_the_api_key_is_sent_but_never_written_anywhere(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    answer = json.dumps({"is_consistent": True, "confidence": 0.9, "reasoning": "the robot does the task"})
    script = Script([("ok", answer)] * 50)
    server = serve_script(script)
    try:
        set_params(
            repo,
            {
                **SMALL,
                "curation": {"l3": {"enabled": True}},
                "vlm": {"endpoint": f"http://127.0.0.1:{server.server_port}/v1", "api_key_env": "E2R_SECRET_KEY"},
            },
        )
        snakemake(repo, "--cores", "2", env={"E2R_SECRET_KEY": SECRET})
        snakemake(repo, "--report", "report.html", env={"E2R_SECRET_KEY": SECRET})
    finally:
        server.shutdown()
    assert script.headers and all(h["Authorization"] == f"Bearer {SECRET}" for h in script.headers)
    audit = json.loads(next((repo / "data/curate/synthetic/viperx/l3").glob("*.json")).read_text())
    assert audit["status"] == "consistent"
    written = _everything_written(repo) + [repo / "report.html", repo / "params.yaml"]
    leaks = [str(p.relative_to(repo)) for p in written if SECRET.encode() in p.read_bytes()]
    assert leaks == []


def test_npy_whose_header_claims_a_huge_array_is_refused_before_reading(tmp_path):
    path = tmp_path / "claims.npy"
    with open(path, "wb") as handle:
        np.lib.format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False, "shape": (10**11,)})
    with pytest.raises(InputError, match=r"claims\.npy: array of shape \(100000000000,\) is over the"):
        load_pickled_npy(path)
