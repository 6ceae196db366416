"""API keys come only from the environment and never reach logs, reports or exported
metadata; without a VLM endpoint no process of the run opens a network connection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ego2robot.io.safe_pickle import load_pickled_npy
from ego2robot.errors import InputError
from tests.helpers import SMALL_SYNTHETIC, copy_repo, set_params, snakemake
from tests.vlm_server import Script, serve_script

SECRET = "sk-e2r-test-0123456789abcdef"
SMALL = {"sources": {"synthetic": SMALL_SYNTHETIC}, "robots": {"use": ["viperx"]}}

# Loaded by every Python process of the run (Snakemake and each job): an inet connection
# attempt is recorded, then refused.
BLOCK_NETWORK = '''
import os, socket
_connect = socket.socket.connect
def _refuse(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        with open(os.environ["E2R_NETWORK_LOG"], "a") as log:
            log.write(f"{os.getpid()} {address}\\n")
        raise OSError("network blocked by the test")
    return _connect(self, address)
socket.socket.connect = _refuse
'''


def _everything_written(repo) -> list:
    out = []
    for folder in ("data", "logs", ".snakemake"):
        out += [p for p in (repo / folder).rglob("*") if p.is_file()]
    return out


@pytest.mark.slow
def test_without_an_endpoint_no_process_opens_a_connection(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    set_params(repo, SMALL)
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BLOCK_NETWORK)
    attempts = tmp_path / "connections.log"
    attempts.touch()
    snakemake(repo, "--cores", "2", env={"PYTHONPATH": str(site), "E2R_NETWORK_LOG": str(attempts)})
    assert (repo / "data/manifests/ego1_robot1.json").is_file()
    assert attempts.read_text() == ""


@pytest.mark.slow
def test_the_api_key_is_sent_but_never_written_anywhere(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    answer = json.dumps({"is_consistent": True, "confidence": 0.9, "reasoning": "the robot does the task"})
    script = Script([("ok", answer)] * 50)
    server = serve_script(script)
    try:
        set_params(repo, {**SMALL, "curation": {"l3": {"enabled": True}},
                          "vlm": {"endpoint": f"http://127.0.0.1:{server.server_port}/v1", "api_key_env": "E2R_SECRET_KEY"}})  # fmt: skip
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
