"""A real single-node SLURM cluster on loopback for the tests (Debian's slurm 22.05 + munge).

:func:`start` writes a ``slurm.conf`` for this machine into a folder, starts ``munged``,
``slurmctld`` and ``slurmd`` directly (no systemd) and waits until the node is idle;
:func:`stop` stops exactly the processes it started, by their ids. Clients find the cluster
through the ``SLURM_CONF`` environment variable :attr:`Cluster.env` sets, and the job steps
inside a job (``srun`` run by the SLURM executor) through ``/etc/slurm/slurm.conf``, which
:func:`start` writes (keeping any file already there) and :func:`stop` restores. Needs root
and the packages ``slurmctld slurmd slurm-client munge`` (``make slurm-deps`` installs them).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

DAEMONS = ("munged", "munge", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo")
NODE = "e2rnode"
SYSTEM_CONF = Path("/etc/slurm/slurm.conf")
MUNGE_SOCKET_DIR = Path("/run/munge")  # munged's default socket folder, where every daemon and client looks


def missing() -> str | None:
    """Why a cluster cannot start here, or None."""
    if os.geteuid() != 0:
        return "needs root (slurmd starts jobs as their user)"
    absent = [d for d in DAEMONS if shutil.which(d) is None and not Path(f"/usr/sbin/{d}").exists()]
    if absent:
        return f"SLURM/munge not installed ({', '.join(absent)}): run `make slurm-deps` as root"
    return None


CLUSTER_NAME = "ego2robot-test"


def _is_ours(conf: bytes) -> bool:
    return f"ClusterName={CLUSTER_NAME}".encode() in conf


def clear_stale() -> list[str]:
    """Remove what a cluster killed before its :func:`stop` left behind (a test run cut
    short): our ``/etc/slurm/slurm.conf`` with no ``slurmctld`` running, and munged's socket
    files with no munged answering. Returns what it removed.

    Why it matters beyond the SLURM test: Snakemake's SLURM executor plugin runs
    ``scontrol show config`` whenever Snakemake starts, and with a configuration whose
    controller is down that call waits out its 10 s timeout — every Snakemake start of the
    suite, hundreds of them, 10 s slower (measured: a dry run 12.7 s against 3.5 s)."""
    removed = []
    if os.geteuid() != 0:
        return removed
    running = (
        shutil.which("pgrep") is None
        or subprocess.run(["pgrep", "-x", "slurmctld"], capture_output=True).returncode == 0
    )
    if not running and SYSTEM_CONF.exists() and _is_ours(SYSTEM_CONF.read_bytes()):
        SYSTEM_CONF.unlink()
        removed.append(str(SYSTEM_CONF))
    socket_dir = MUNGE_SOCKET_DIR
    if (socket_dir / "munge.socket.2").exists() and shutil.which("munge") and not _munge_answers():
        for stale in ("munge.socket.2", "munge.socket.2.lock", "munged.pid"):
            if (socket_dir / stale).exists():
                (socket_dir / stale).unlink()
                removed.append(str(socket_dir / stale))
    return removed


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Cluster:
    folder: Path
    processes: list[subprocess.Popen] = field(default_factory=list)
    saved_conf: bytes | None = None

    @property
    def env(self) -> dict[str, str]:
        return {**os.environ, "SLURM_CONF": str(self.folder / "slurm.conf")}


def _config(folder: Path, cpus: int, memory_mb: int) -> str:
    ctl, node = _free_port(), _free_port()
    return "\n".join(
        [
            f"ClusterName={CLUSTER_NAME}",
            f"SlurmctldHost={socket.gethostname().split('.')[0]}(127.0.0.1)",
            f"SlurmctldPort={ctl}",
            f"SlurmdPort={node}",
            "SlurmUser=root",
            "SlurmdUser=root",
            "AuthType=auth/munge",
            f"StateSaveLocation={folder}/state",
            f"SlurmdSpoolDir={folder}/spool",
            f"SlurmctldPidFile={folder}/slurmctld.pid",
            f"SlurmdPidFile={folder}/slurmd.pid",
            f"SlurmctldLogFile={folder}/slurmctld.log",
            f"SlurmdLogFile={folder}/slurmd.log",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "MpiDefault=none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core_Memory",
            "ReturnToService=2",
            "MinJobAge=300",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/none",
            "SchedulerType=sched/backfill",
            "SchedulerParameters=sched_interval=1",
            "MessageTimeout=30",
            f"NodeName={NODE} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN",
            f"PartitionName=main Nodes={NODE} Default=YES MaxTime=INFINITE State=UP",
            "",
        ]
    )


def _memory_mb() -> int:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemTotal:"):
            return int(line.split()[1]) // 1024 - 2048
    return 4000


def start(folder: Path, cpus: int = 2, timeout_s: float = 120.0) -> Cluster:
    """Start munged, slurmctld and slurmd with their state under ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for sub in ("state", "spool", "munge"):
        (folder / sub).mkdir(exist_ok=True)
    (folder / "slurm.conf").write_text(_config(folder, cpus, _memory_mb()))
    cluster = Cluster(folder)
    SYSTEM_CONF.parent.mkdir(parents=True, exist_ok=True)
    clear_stale()
    # A file of our own there is a leftover, not the machine's configuration: not restored.
    existing = SYSTEM_CONF.read_bytes() if SYSTEM_CONF.exists() else None
    cluster.saved_conf = None if existing is None or _is_ours(existing) else existing
    shutil.copyfile(folder / "slurm.conf", SYSTEM_CONF)
    munge_key = Path("/etc/munge/munge.key")
    if not munge_key.exists():
        subprocess.run(["mungekey", "--create", "--keyfile", str(munge_key)], check=True)
        shutil.chown(munge_key, "munge", "munge")
        munge_key.chmod(0o400)
    socket_dir = MUNGE_SOCKET_DIR
    socket_dir.mkdir(parents=True, exist_ok=True)
    shutil.chown(socket_dir, "munge", "munge")
    if not _munge_answers():
        # (A munged killed without its shutdown leaves its socket behind, and every daemon
        # then fails to authenticate: clear_stale above removed it.)
        cluster.processes.append(
            subprocess.Popen(
                ["runuser", "-u", "munge", "--", "munged", "--foreground"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        _wait(_munge_answers, timeout_s, "munged to answer on its socket")
    env = cluster.env
    # The daemon writes to its own copy of the file descriptor: ours can close at once.
    with open(folder / "slurmctld.err", "w") as err:
        cluster.processes.append(
            subprocess.Popen(["slurmctld", "-D", "-i"], env=env, stdout=subprocess.DEVNULL, stderr=err)
        )
    time.sleep(1.0)
    with open(folder / "slurmd.err", "w") as err:
        cluster.processes.append(
            subprocess.Popen(["slurmd", "-D", "-N", NODE], env=env, stdout=subprocess.DEVNULL, stderr=err)
        )

    def idle() -> bool:
        out = subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True, text=True)
        return out.returncode == 0 and out.stdout.strip() == "idle"

    try:
        _wait(idle, timeout_s, "the node to be idle (see slurmctld.log / slurmd.log)")
    except TimeoutError as error:
        stop(cluster)
        # CI shows only the traceback: carry the daemons' last words in it.
        raise TimeoutError(
            f"{error}\nslurmd.log:\n{_tail(folder / 'slurmd.log')}\nslurmctld.log:\n{_tail(folder / 'slurmctld.log')}"
        ) from None
    return cluster


def _munge_answers() -> bool:
    """Whether a munged is up and answers on its socket (not merely whether the socket exists)."""
    try:
        return subprocess.run(["munge", "-n"], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _tail(path: Path, lines: int = 5) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) if path.exists() else "(none)"


def _wait(ready, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if ready():
            return
        time.sleep(0.5)
    raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")


def stop(cluster: Cluster) -> None:
    """Stop the daemons this cluster started (newest first), by process id."""
    for proc in reversed(cluster.processes):
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    cluster.processes.clear()
    if cluster.saved_conf is not None:
        SYSTEM_CONF.write_bytes(cluster.saved_conf)
    elif SYSTEM_CONF.exists():
        SYSTEM_CONF.unlink()
