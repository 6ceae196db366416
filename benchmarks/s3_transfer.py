"""Requests and bytes a workflow run on S3 costs, per job and per episode (docs/storage.md).

Runs ``snakemake --workflow-profile workflow/profiles/s3`` in a throw-away copy of the
repository against moto's S3 server on loopback (:mod:`ego2robot.evaluation.s3_server`), into
``s3://ego2robot-bench/run``, and reads back:

- the server's request log (one line per HTTP request): requests by kind — object uploads
  (PUT), downloads (GET), existence checks (HEAD), listings (GET on the bucket), bucket checks
  (HEAD on the bucket);
- the relay's byte counts: client → server and server → client, HTTP headers included;
- the bucket: bytes stored, by top folder;
- Snakemake's log: each job's stored inputs and outputs, from which the bytes a job would
  download and upload when it runs alone (a Kubernetes pod: no local copies shared between
  jobs) are summed.

``--config small`` is the tests' small configuration (``SMALL_SYNTHETIC``: one 1 s episode at
160 × 120, one arx_l5); ``shared`` the shared test run (two 2 s episodes, two morphologies);
``demo`` the shipped params.yaml (4 episodes × 15 morphologies, ~15 min of CPU). Prints one line
per figure, then ``s3_transfer {json}``.

    python benchmarks/s3_transfer.py [--config small|shared|demo] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from ego2robot.evaluation import s3_server
from ego2robot.evaluation.workspace import SHARED_RUN, SMALL_SYNTHETIC, copy_repo, set_params, workflow_env

BUCKET = "ego2robot-bench"
PREFIX = "run"
CONFIGS = {
    "small": {"sources": {"synthetic": SMALL_SYNTHETIC}, "robots": {"use": "arx1"}},
    "shared": SHARED_RUN,
    "demo": None,
}


def request_kind(method: str, path: str) -> str:
    """What an S3 request was, from its method and path (``/bucket/key?query``)."""
    key = path.split("?", 1)[0].strip("/").partition("/")[2]
    if not key:  # on the bucket: a listing (ListObjects v1 or v2) or its existence (HeadBucket)
        return {"GET": "list", "HEAD": "bucket exists", "PUT": "create bucket"}.get(method, f"bucket {method}")
    return {"PUT": "upload", "GET": "download", "HEAD": "exists", "DELETE": "delete"}.get(method, method)


def job_transfers(log: str) -> list[dict]:
    """Per job of Snakemake's log: its rule and the ``s3://`` queries of its inputs and outputs."""
    jobs, job = [], None
    for line in log.splitlines():
        if m := re.match(r"^(?:local)?(?:rule|checkpoint) (\w+):\s*$", line):
            job = {"rule": m.group(1), "inputs": [], "outputs": []}
            jobs.append(job)
        elif job is not None and (m := re.match(r"^\s+(input|output|log|benchmark): (.*)$", line)):
            queries = re.findall(r"(s3://\S+?)(?:,|\s|$)", m.group(2))
            job["inputs" if m.group(1) == "input" else "outputs"].extend(queries)
    return [j for j in jobs if j["rule"] != "all"]


def sizes_of(queries: list[str], objects: dict[str, int]) -> int:
    """Bytes of the stored objects ``queries`` name (a folder: every object under it)."""
    total = 0
    for query in queries:
        key = query.split("://", 1)[1].partition("/")[2]
        total += objects.get(key, 0) or sum(size for k, size in objects.items() if k.startswith(key + "/"))
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", choices=sorted(CONFIGS), default="small")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it (default: a temporary one)")
    args = parser.parse_args()

    work = args.keep or Path(tempfile.mkdtemp(prefix="s3_transfer-"))
    repo = copy_repo(work / "repo")
    if CONFIGS[args.config]:
        set_params(repo, CONFIGS[args.config])
    server = s3_server.start(work / "server", bucket=BUCKET)
    try:
        server.mark()
        start = time.monotonic()
        run = subprocess.run(
            [sys.executable, "-m", "snakemake", "--cores", "2", "--workflow-profile", "workflow/profiles/s3"]
            + ["--default-storage-prefix", f"s3://{BUCKET}/{PREFIX}"],
            cwd=repo,
            env={**workflow_env(), **server.env},
            capture_output=True,
            text=True,
        )
        wall = time.monotonic() - start
        if run.returncode != 0:
            raise SystemExit(f"the run failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
        requests = server.requests()
        up, down = server.relay.bytes_up, server.relay.bytes_down
        objects = server.objects(PREFIX + "/")
    finally:
        s3_server.stop(server)

    jobs = job_transfers(run.stdout + run.stderr)
    episodes = len({tuple(k.split("/")[3:5]) for k in objects if k.startswith(f"{PREFIX}/data/episodes/")})
    kinds = Counter(request_kind(method, path) for method, path, _ in requests)
    stored = Counter()
    for key, size in objects.items():
        parts = key.split("/")
        stored["/".join(parts[1:3])] += size
    pod_down = sum(sizes_of(j["inputs"], objects) for j in jobs)
    pod_up = sum(sizes_of(j["outputs"], objects) for j in jobs)
    by_rule = Counter(j["rule"] for j in jobs)
    summary = {
        "config": args.config,
        "wall_s": round(wall, 1),
        "jobs": len(jobs),
        "episodes": episodes,
        "requests": len(requests),
        "requests_by_kind": dict(kinds.most_common()),
        "requests_per_job": round(len(requests) / max(1, len(jobs)), 1),
        "relay_bytes_up": up,
        "relay_bytes_down": down,
        "objects": len(objects),
        "bytes_stored": sum(objects.values()),
        "bytes_stored_by_folder": dict(sorted(stored.items())),
        "pod_bytes_down": pod_down,
        "pod_bytes_up": pod_up,
        "jobs_by_rule": dict(sorted(by_rule.items())),
    }
    print(f"{args.config}: {len(jobs)} jobs, {episodes} episode(s), {wall:.1f} s")
    print(f"requests: {len(requests)} ({summary['requests_per_job']} per job): {dict(kinds.most_common())}")
    print(f"on the wire: {up / 1e6:.2f} MB up, {down / 1e6:.2f} MB down (this run, local copies kept)")
    print(f"stored: {len(objects)} objects, {sum(objects.values()) / 1e6:.2f} MB")
    print(f"each job alone (Kubernetes pods): {pod_down / 1e6:.2f} MB down, {pod_up / 1e6:.2f} MB up")
    print("s3_transfer " + json.dumps(summary))


if __name__ == "__main__":
    main()
