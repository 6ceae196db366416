"""Snakemake's report of the shared small run opens in headless Chromium and its images are real
figures (not blank)."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from tests.helpers import snakemake

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="no headless Chromium (make report-deps installs Debian's chromium as root)")
def test_report_opens_in_chromium_with_non_empty_images(finished_run, tmp_path):
    report = tmp_path / "report.html"  # written outside the shared run, which tests only read
    snakemake(finished_run.repo, "--report", str(report))
    html = report.read_text()
    # The report's results table embeds every figure as a data URI: decode each and check it
    # is a real picture.
    block = re.search(r'<script id="results">\s*var results = (\{.*?\});?\s*</script>', html, re.S)
    assert block, "no results table in the report"
    results = json.loads(block.group(1))
    assert {r["filename"] for r in results.values()} == {"contact_sheet.png", "trajectory.png", "base.png",
                                                          "curation.png", "robots.png"}  # fmt: skip
    for result in results.values():
        payload = result["data_uri"].split("base64,", 1)[1]
        image = cv2.imdecode(np.frombuffer(base64.b64decode(payload), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and min(image.shape[:2]) > 50 and image.std() > 5, result["filename"]
    for category in ("Visual alignment", "Gripper trajectories", "Base search", "Curation", "Robot gallery"):
        assert category in html
    shot = tmp_path / "report.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1280,900", "--virtual-time-budget=10000", f"--screenshot={shot}",
                    report.as_uri()], check=True, capture_output=True, timeout=120)  # fmt: skip
    page = cv2.imread(str(shot))
    assert page is not None and page.std() > 5  # the report rendered, not a blank page
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000",
                          "--dump-dom", report.as_uri()], check=True, capture_output=True, text=True,
                         timeout=120).stdout  # fmt: skip
    assert "Ego2Robot" in dom or "Curation" in dom
