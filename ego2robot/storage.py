"""The workflow on object storage (docs/storage.md): what the Snakefile needs beyond Snakemake's
own storage handling when it runs with ``--default-storage-provider s3``.

Snakemake maps every path a rule names to ``<prefix>/<path>`` in the bucket, retrieves a job's
inputs to local copies under ``.snakemake/storage/s3/<bucket>/<prefix>/`` before it runs and
stores its outputs after; the steps only ever open those local copies. This module holds the
rest: the check at workflow start that the bucket is there and the credentials are accepted
(one line naming the bucket, instead of a traceback, or a bucket the S3 plugin would silently
create), the one-line summary of a run whose transfers failed, and the mapping from a local
copy back to the path the workflow names (what a manifest records).

No step imports it to talk to S3: the check runs in the Snakefile (``workflow/rules/
common.smk``), with the S3 storage plugin's own client.
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import re
import sys
from pathlib import Path

from ego2robot.errors import StorageError

# Set by common.smk when a default storage provider is in use: the folder of the local copies
# (``.snakemake/storage/<provider>/<bucket>/<prefix>``). Jobs inherit it from Snakemake.
ROOT_ENV = "EGO2ROBOT_STORAGE_ROOT"


def split_query(query: str) -> tuple[str, str]:
    """``s3://bucket/some/key`` → ``("bucket", "some/key")``."""
    rest = query.split("://", 1)[-1]
    bucket, _, key = rest.partition("/")
    return bucket, key.strip("/")


def workflow_path(path: str | os.PathLike) -> str:
    """The path the workflow names for ``path``: a local copy of a stored file
    (``.snakemake/storage/s3/<bucket>/<prefix>/data/x``) becomes ``data/x``; any other path
    is returned as it is."""
    text = str(path)
    root = os.environ.get(ROOT_ENV)
    if root:
        for candidate in (root, str(Path(root).resolve())):
            if text.startswith(candidate.rstrip("/") + "/"):
                return text[len(candidate.rstrip("/")) + 1 :]
    return text


def check_s3_bucket(client, query: str, endpoint: str | None) -> None:
    """Raise :class:`StorageError` (one line naming the bucket and prefix) unless ``client``
    can list ``query``'s bucket under its prefix: a missing bucket, credentials the server
    refuses, or a server that does not answer. One request (``ListObjectsV2``, one key)."""
    import botocore.exceptions

    bucket, prefix = split_query(query)
    where = endpoint or "AWS S3"
    try:
        client.list_objects_v2(Bucket=bucket, Prefix=f"{prefix}/" if prefix else "", MaxKeys=1)
    except botocore.exceptions.ClientError as exc:
        code = exc.response.get("Error", {}).get("Code", "")
        message = exc.response.get("Error", {}).get("Message", "") or str(exc)
        if code in ("NoSuchBucket", "404"):
            problem = (
                f"bucket {bucket!r} does not exist at {where} (create it first: the workflow never creates buckets)"
            )
        elif code in ("InvalidAccessKeyId", "SignatureDoesNotMatch", "InvalidToken", "ExpiredToken", "403"):
            problem = (
                f"the credentials were refused by {where} ({code}: {message}); set AWS_ACCESS_KEY_ID and "
                "AWS_SECRET_ACCESS_KEY (or AWS_PROFILE) in the environment"
            )
        elif code == "AccessDenied":
            problem = f"access denied by {where} ({message}): the credentials may not list this bucket"
        else:
            problem = f"{where} answered {code or 'an error'}: {message}"
        raise StorageError(query, problem) from None
    except (botocore.exceptions.EndpointConnectionError, botocore.exceptions.ConnectTimeoutError) as exc:
        raise StorageError(query, f"S3 endpoint {where} does not answer ({type(exc).__name__})") from None
    except botocore.exceptions.NoCredentialsError:
        raise StorageError(
            query, "no credentials: set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY (or AWS_PROFILE) in the environment"
        ) from None


# How Snakemake's storage layer words a failed transfer (snakemake-interface-storage-plugins'
# managed_* methods): the operation, the object's query, and on the next line the cause.
_FAILED = re.compile(
    r"Failed to (store output in storage|retrieve storage object from|check existence of|get mtime of"
    r"|get size of|get checksum of|remove storage object) (\S+)\s*\n\s*(?:Cause: )?([A-Za-z_.]+(?:Error|Exception)?: [^\n]+)"
)
_ACTIONS = {
    "store output in storage": "upload failed",
    "retrieve storage object from": "download failed",
    "check existence of": "existence check failed",
    "get mtime of": "modification time check failed",
    "get size of": "size check failed",
    "get checksum of": "checksum check failed",
    "remove storage object": "removal failed",
}


def transfer_failures(text: str) -> list[str]:
    """One line per stored object whose transfer Snakemake reports as failed in ``text``:
    ``<query>: <what failed> (<cause>)``, first cause per object, in the order given."""
    out: dict[str, str] = {}
    for action, query, cause in _FAILED.findall(text):
        out.setdefault(query.rstrip(".:"), f"{_ACTIONS[action]} ({cause.strip()})")
    return [f"{query}: {problem}" for query, problem in out.items()]


class TransferSummary(logging.Handler):
    """Collects the failed transfers Snakemake logs (its error for a failed upload or download
    spans three lines and names the cause apart from the object) and prints one line per
    object, ``storage s3://bucket/key: upload failed (cause)``, when the process exits: the
    last lines a user sees. Installed by common.smk in the main process."""

    def __init__(self) -> None:
        super().__init__(level=logging.WARNING)
        self.lines: dict[str, None] = {}
        atexit.register(self.flush_summary)

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
        except Exception:  # a record we cannot format is none of ours
            return
        for line in transfer_failures(text):
            self.lines.setdefault(line)

    def flush_summary(self) -> None:
        for line in self.lines:
            print(f"storage {line}", file=sys.stderr, flush=True)


def install_transfer_summary() -> TransferSummary:
    """Attach a :class:`TransferSummary` to Snakemake's logger (once per process)."""
    logger = logging.getLogger("snakemake.logging")
    for handler in logger.handlers:
        if isinstance(handler, TransferSummary):
            return handler
    handler = TransferSummary()
    logger.addHandler(handler)
    return handler


# Uploads in flight, one file each, in the working tree: an upload cut short (the server went
# away, the process was killed) leaves its file behind.
JOURNAL = Path(".snakemake") / "ego2robot-uploads"


def journal_uploads(cls: type, journal: Path = JOURNAL) -> None:
    """Record every upload the storage plugin's object class ``cls`` makes (a file in
    ``journal`` naming the object, removed once the upload finished).

    Why: when Snakemake's own upload of a finished job's outputs fails (a folder output is
    uploaded file by file), it drops the job's "incomplete" mark together with the error, and a
    folder of which one file reached the bucket counts as present on the next run, so the job
    would not run again and its consumers would read a partial folder. The journal is what
    :func:`remove_cut_uploads` reads at the next start."""
    if getattr(cls, "_ego2robot_journal", None) is not None:
        return
    original = cls.store_object

    def store_object(self):
        journal.mkdir(parents=True, exist_ok=True)
        entry = journal / hashlib.sha256(self.query.encode()).hexdigest()[:32]
        entry.write_text(self.query + "\n")
        original(self)
        entry.unlink(missing_ok=True)

    cls.store_object = store_object
    cls._ego2robot_journal = journal


def is_dry_run(argv: list[str]) -> bool:
    """Whether Snakemake's command line asks for a dry run (``-n``, ``-np``, ``--dry-run``):
    the Snakefile is read before Snakemake sets its executor, so ``workflow.dryrun`` cannot
    tell yet."""
    return any(
        arg in ("--dry-run", "--dryrun") or (re.fullmatch(r"-[A-Za-z]+", arg) is not None and "n" in arg)
        for arg in argv[1:]
    )


def cut_uploads(prefix: str, journal: Path = JOURNAL) -> list[tuple[Path, str]]:
    """(journal entry, ``s3://`` query) of each upload an earlier run under ``prefix``
    (``s3://bucket/folder``) did not finish; entries of another prefix (an earlier run
    elsewhere) are left for a run there."""
    if not journal.is_dir():
        return []
    under = prefix.rstrip("/") + "/"
    entries = [(entry, entry.read_text().strip()) for entry in sorted(journal.iterdir()) if entry.is_file()]
    return [(entry, query) for entry, query in entries if query.startswith(under)]


def remove_cut_uploads(client, prefix: str, journal: Path = JOURNAL) -> list[str]:
    """Delete from the bucket what each unfinished upload of an earlier run under ``prefix``
    (``s3://bucket/folder``) left (the object, or every object under a folder's key), so that
    Snakemake sees the output missing and runs its job again; one line per object, for the
    log."""
    said = []
    for entry, query in cut_uploads(prefix, journal):
        bucket, key = split_query(query)
        keys = sorted(
            {
                o["Key"]
                for page in client.get_paginator("list_objects_v2").paginate(Bucket=bucket, Prefix=key)
                for o in page.get("Contents", [])
                if o["Key"] == key or o["Key"].startswith(key + "/")
            }
        )
        for start in range(0, len(keys), 1000):
            chunk = keys[start : start + 1000]
            client.delete_objects(Bucket=bucket, Delete={"Objects": [{"Key": k} for k in chunk], "Quiet": True})
        entry.unlink()
        said.append(
            f"storage {query}: its upload was cut off in an earlier run; removed {len(keys)} object(s), its job runs again"
        )
    return said
