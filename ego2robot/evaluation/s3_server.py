"""A real S3 API server on loopback for the tests and ``benchmarks/s3_transfer.py``: moto's
standalone server (``moto_server``, installed by ``make install`` through the ``dev`` extra's
``moto[server]``) behind a small TCP relay.

:func:`start` starts ``moto_server`` on a free loopback port with IAM authentication on
(``INITIAL_NO_AUTH_ACTION_COUNT``: the first three requests create a user, its access key and
its policy; from then on every request must be signed with that key, so wrong credentials are
refused as on AWS), creates the bucket and starts the relay. Clients (Snakemake's S3 storage
plugin, DVC's ``dvc-s3``, boto3) talk to the relay's address, :attr:`Server.endpoint`, with
:attr:`Server.env`'s credentials.

The relay is what lets a test take the server away mid-run and bring it back with its objects:
moto keeps its buckets in memory, so stopping the process would lose them. :meth:`Relay.stop`
closes the listening socket and every open connection (clients then get "connection refused",
as from a server that went down); :meth:`Relay.start` listens on the same port again. It also
counts the bytes it forwards each way (the cost figures of docs/storage.md).

:meth:`Server.requests` reads moto's request log (werkzeug's access log: one line per HTTP
request, with its method, path and status). :func:`stop` stops the relay and the server
process it started, by its id.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

REGION = "us-east-1"
# Requests moto serves before it checks credentials: create_user, create_access_key,
# put_user_policy (moto counts every request it answers, these three included).
_SETUP_REQUESTS = 3
_ALLOW_ALL = '{"Version": "2012-10-17", "Statement": [{"Effect": "Allow", "Action": "*", "Resource": "*"}]}'


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Relay:
    """A TCP relay from ``127.0.0.1:port`` to ``127.0.0.1:target`` that can be stopped (every
    connection closed, nothing listening) and started again on the same port."""

    def __init__(self, target: int):
        self.target = target
        self.port = _free_port()
        self.bytes_up = 0  # client → server (requests, uploads)
        self.bytes_down = 0  # server → client (responses, downloads)
        self._lock = threading.Lock()
        self._listener: socket.socket | None = None
        self._open: set[socket.socket] = set()
        self._cut: tuple[re.Pattern[bytes], int] | None = None

    def cut_on(self, pattern: str, count: int = 1) -> None:
        """Stop the relay (as :meth:`stop`) when the ``count``-th client request whose bytes
        match ``pattern`` (e.g. ``PUT /bucket/prefix/data/episodes/``) arrives, before it
        reaches the server: the server "goes away" at a chosen point of a run."""
        self._cut = (re.compile(pattern.encode()), count)

    def start(self) -> None:
        listener = socket.socket()
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(("127.0.0.1", self.port))
        listener.listen(64)
        self._listener = listener
        threading.Thread(target=self._accept, args=(listener,), daemon=True).start()

    def stop(self) -> None:
        listener, self._listener = self._listener, None
        if listener is not None:
            with contextlib.suppress(OSError):
                listener.shutdown(socket.SHUT_RDWR)
            listener.close()
        with self._lock:
            conns, self._open = list(self._open), set()
        for conn in conns:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
            conn.close()

    @property
    def running(self) -> bool:
        return self._listener is not None

    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                client, _ = listener.accept()
            except OSError:
                return  # stopped
            try:
                upstream = socket.create_connection(("127.0.0.1", self.target))
            except OSError:
                client.close()
                continue
            with self._lock:
                if self._listener is not listener:  # stopped meanwhile
                    client.close()
                    upstream.close()
                    return
                self._open |= {client, upstream}
            threading.Thread(target=self._pump, args=(client, upstream, "up"), daemon=True).start()
            threading.Thread(target=self._pump, args=(upstream, client, "down"), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, direction: str) -> None:
        try:
            while chunk := src.recv(65536):
                if direction == "up" and self._cut is not None and self._cut[0].search(chunk):
                    pattern, left = self._cut
                    self._cut = (pattern, left - 1) if left > 1 else None
                    if left == 1:
                        self.stop()
                        return
                dst.sendall(chunk)
                with self._lock:
                    if direction == "up":
                        self.bytes_up += len(chunk)
                    else:
                        self.bytes_down += len(chunk)
        except OSError:
            pass
        finally:
            for sock in (src, dst):
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)
            with self._lock:
                self._open.discard(src)
                self._open.discard(dst)
            src.close()


@dataclass
class Server:
    """A running moto server, its relay and the credentials of its one user."""

    process: subprocess.Popen
    relay: Relay
    log: Path
    bucket: str
    access_key: str
    secret_key: str
    _log_offset: int = field(default=0)

    @property
    def endpoint(self) -> str:
        return f"http://127.0.0.1:{self.relay.port}"

    @property
    def env(self) -> dict[str, str]:
        """What a client needs, from the environment only: the credentials (boto3 and
        Snakemake's S3 plugin read ``AWS_*``) and the endpoint for Snakemake's plugin
        (``SNAKEMAKE_STORAGE_S3_ENDPOINT_URL``); DVC's endpoint is its remote's
        ``endpointurl``."""
        return {
            "AWS_ACCESS_KEY_ID": self.access_key,
            "AWS_SECRET_ACCESS_KEY": self.secret_key,
            "AWS_DEFAULT_REGION": REGION,
            "SNAKEMAKE_STORAGE_S3_ENDPOINT_URL": self.endpoint,
            # never read a developer's own ~/.aws files (an empty file: aiobotocore refuses
            # /dev/null)
            "AWS_CONFIG_FILE": str(self.log.parent / "aws-config"),
            "AWS_SHARED_CREDENTIALS_FILE": str(self.log.parent / "aws-config"),
        }

    def client(self):
        """A boto3 S3 client for the bucket's owner (talking to the server directly, not
        through the relay)."""
        import boto3

        return boto3.client(
            "s3",
            endpoint_url=f"http://127.0.0.1:{self.relay.target}",
            region_name=REGION,
            aws_access_key_id=self.access_key,
            aws_secret_access_key=self.secret_key,
        )

    def objects(self, prefix: str = "") -> dict[str, int]:
        """Every key under ``prefix`` in the bucket → its size in bytes."""
        out = {}
        for page in self.client().get_paginator("list_objects_v2").paginate(Bucket=self.bucket, Prefix=prefix):
            out.update({o["Key"]: o["Size"] for o in page.get("Contents", [])})
        return out

    def download(self, prefix: str, dest: Path) -> list[Path]:
        """Every object under ``prefix/`` written to ``dest`` (the prefix cut off)."""
        client, written = self.client(), []
        for key in self.objects(prefix.rstrip("/") + "/"):
            target = dest / key[len(prefix.rstrip("/")) + 1 :]
            target.parent.mkdir(parents=True, exist_ok=True)
            client.download_file(self.bucket, key, str(target))
            written.append(target)
        return written

    def mark(self) -> None:
        """Start counting requests and relayed bytes from here (:meth:`requests`)."""
        self._log_offset = self.log.stat().st_size
        self.relay.bytes_up = self.relay.bytes_down = 0

    def requests(self) -> list[tuple[str, str, int]]:
        """(method, path, status) of every request moto answered since :meth:`mark`."""
        with self.log.open("rb") as handle:
            handle.seek(self._log_offset)
            text = handle.read().decode(errors="replace")
        found = re.findall(r'"([A-Z]+) (\S+) HTTP/[\d.]+" (\d{3})', text)
        return [(method, path, int(status)) for method, path, status in found]


def missing() -> str | None:
    """Why a server cannot start here, or None."""
    binary = Path(sys.executable).parent / "moto_server"
    if not binary.exists():
        return "moto_server not installed: run `make install` (the dev extra's moto[server])"
    return None


def start(folder: Path, bucket: str = "ego2robot-test") -> Server:
    """Start moto's server (its log in ``folder``), its user and ``bucket``, and the relay."""
    import boto3

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "aws-config").touch()
    port = _free_port()
    log = folder / "moto_server.log"
    env = {
        **os.environ,
        "INITIAL_NO_AUTH_ACTION_COUNT": str(_SETUP_REQUESTS),
        "MOTO_ALLOW_NONEXISTENT_REGION": "false",
    }
    with log.open("wb") as out:
        process = subprocess.Popen(
            [str(Path(sys.executable).parent / "moto_server"), "-H", "127.0.0.1", "-p", str(port)],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
    deadline = time.monotonic() + 60
    while True:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
            break
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            raise RuntimeError(f"moto_server did not start:\n{log.read_text()[-2000:]}")
        time.sleep(0.2)
    iam = boto3.client(
        "iam",
        endpoint_url=f"http://127.0.0.1:{port}",
        region_name=REGION,
        aws_access_key_id="setup",
        aws_secret_access_key="setup",
    )
    iam.create_user(UserName="ego2robot")
    key = iam.create_access_key(UserName="ego2robot")["AccessKey"]
    iam.put_user_policy(UserName="ego2robot", PolicyName="all", PolicyDocument=_ALLOW_ALL)
    relay = Relay(port)
    relay.start()
    server = Server(process, relay, log, bucket, key["AccessKeyId"], key["SecretAccessKey"])
    server.client().create_bucket(Bucket=bucket)
    return server


def stop(server: Server) -> None:
    """Stop the relay and the server process :func:`start` started (by its id)."""
    server.relay.stop()
    if server.process.poll() is None:
        os.killpg(server.process.pid, signal.SIGTERM)
        try:
            server.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(server.process.pid, signal.SIGKILL)
            server.process.wait()
