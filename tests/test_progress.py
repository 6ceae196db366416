"""Progress lines go to the job log; the run summary and data/failures.json read what a run left."""

from __future__ import annotations

import json
import logging

from ego2robot.progress import progress, run_summary, write_failures


def test_progress_logs_its_bar(caplog):
    with caplog.at_level(logging.INFO, logger="ego2robot.progress"):
        assert list(progress(range(5), total=5, desc="render", interval_s=0.0)) == list(range(5))
    assert any("render" in r.getMessage() and "5/5" in r.getMessage() for r in caplog.records)


def test_failures_list_the_one_line_errors_of_failed_jobs(tmp_path):
    (tmp_path / "logs/render/synthetic").mkdir(parents=True)
    (tmp_path / "logs/render/synthetic/bad.log").write_text(
        "2026-12-15 03:42:32,904 INFO render started\n"
        "2026-12-15 03:42:33,001 ERROR data/episodes/synthetic/bad/rgb.mp4: video is corrupt or truncated\n"
    )
    (tmp_path / "logs/render/synthetic/good.log").write_text("2026-12-15 03:42:32,904 INFO wrote it\n")
    found = write_failures(tmp_path)
    assert found == [
        {
            "log": "logs/render/synthetic/bad.log",
            "error": "data/episodes/synthetic/bad/rgb.mp4: video is corrupt or truncated",
        }
    ]
    assert json.loads((tmp_path / "data/failures.json").read_text()) == found
    summary = run_summary(tmp_path)
    assert "1 failed job(s)" in summary and "video is corrupt" in summary
