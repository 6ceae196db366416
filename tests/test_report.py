"""Snakemake's report of the shared small run opens in headless Chromium and its images are real
figures (not blank)."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers import snakemake

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.slow
@pytest.mark.skipif(
    CHROMIUM is None, reason="no headless Chromium (make report-deps installs Debian's chromium as root)"
)
def test_report_opens_in_chromium_with_non_empty_images(finished_run, tmp_path):
    report = tmp_path / "report.html"  # written outside the shared run, which tests only read
    snakemake(finished_run.repo, "--report", str(report))
    html = report.read_text()
    # The report's results table embeds every figure as a data URI: decode each and check it
    # is a real picture.
    block = re.search(r'<script id="results">\s*var results = (\{.*?\});?\s*</script>', html, re.S)
    assert block, "no results table in the report"
    results = json.loads(block.group(1))
    assert {r["filename"] for r in results.values()} == {
        "contact_sheet.png",
        "trajectory.png",
        "base.png",
        "curation.png",
        "robots.png",
    }
    for result in results.values():
        payload = result["data_uri"].split("base64,", 1)[1]
        image = cv2.imdecode(np.frombuffer(base64.b64decode(payload), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and min(image.shape[:2]) > 50 and image.std() > 5, result["filename"]
    for category in ("Visual alignment", "Gripper trajectories", "Base search", "Curation", "Robot gallery"):
        assert category in html
    shot = tmp_path / "report.png"
    headless(["--hide-scrollbars", "--window-size=1280,900", f"--screenshot={shot}", report.as_uri()], tmp_path)
    page = cv2.imread(str(shot))
    assert page is not None and page.std() > 5  # the report rendered, not a blank page
    dom = headless(["--dump-dom", report.as_uri()], tmp_path)
    assert "Ego2Robot" in dom or "Curation" in dom


def headless(args: list[str], tmp_path: Path, timeout_s: float = 120.0) -> str:
    """Run headless Chromium on ``args``; return what it printed on stdout.

    Chromium's output goes to files, not pipes, its stdin is closed, and it runs in its own
    session: on a machine whose sandboxed kernel leaves Chromium's processes spinning (seen here,
    where they outlived SIGKILL), a pipe they hold open would block the test, its xdist worker
    and ``make test`` for good. On a timeout the whole process group is killed and the test
    fails, without waiting on processes that do not die. ``--no-zygote`` starts no zygote
    processes, the ones seen spinning.
    """
    profile = tmp_path / "chromium-profile"
    out, err = tmp_path / "chromium.out", tmp_path / "chromium.err"
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--no-zygote",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        f"--user-data-dir={profile}",
        "--virtual-time-budget=10000",
        *args,
    ]
    with open(out, "wb") as stdout, open(err, "wb") as stderr:
        process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr, start_new_session=True
        )
        try:
            returncode = process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=5)
            pytest.fail(f"headless Chromium did not finish in {timeout_s:.0f} s: {' '.join(args[-2:])}")
    assert returncode == 0, f"Chromium exited {returncode}: {err.read_text()[-2000:]}"
    return out.read_text(errors="replace")
