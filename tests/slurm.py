"""A throwaway single-node Slurm cluster on this machine, for the slow tests and ``make slurm``.

Slurm 22.05 from Debian's packages (``slurm-wlm``, ``slurmdbd``, ``munge``, ``mariadb-server``;
installed when missing and we are root). Everything the cluster writes is in one folder::

    munge/            its own munge key, socket, log (owned by the munge user)
    mysql/            a MariaDB data directory for the accounting database (sacct needs it)
    state/, spool/    slurmctld's StateSaveLocation, slurmd's SlurmdSpoolDir
    slurm.conf, slurmdbd.conf, *.log, pids.json (what ``stop`` ends, by pid)

Each daemon listens on 127.0.0.1 on free ports and finds munge through its own socket
(``AuthInfo=socket=``), so a system cluster on the same host is not touched; if any Slurm
daemon already runs on this host that this folder did not start, ``start`` refuses. The
client commands (``sinfo``, ``sbatch``, ``sacct``; submitit's calls) find this cluster through
``SLURM_CONF=<folder>/slurm.conf``.

    python -m tests.slurm start [--dir .slurm]     python -m tests.slurm stop     ... status
"""
from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

from tests.helpers import free_port

PACKAGES = ("slurm-wlm", "slurmdbd", "munge", "mariadb-server")
DAEMONS = ("munged", "mariadbd", "slurmdbd", "slurmctld", "slurmd")  # in start order
PARTITION = "debug"


class SlurmError(RuntimeError):
    pass


def _have() -> bool:
    return all(shutil.which(p) or Path("/usr/sbin", p).exists()
               for p in ("munged", "mungekey", "mariadbd", "slurmdbd", "slurmctld", "slurmd", "sbatch"))


def ensure_slurm(install: bool = True, timeout: float = 300) -> None:
    """Slurm, munge and MariaDB are installed; installs Debian's packages when missing.

    Args:
        install: apt-get install the packages when missing (needs root and apt-get).
        timeout: seconds the whole installation may take.

    Raises:
        SlurmError: they are missing and cannot be installed.
    """
    if _have():
        return
    if not install or os.geteuid() != 0 or not shutil.which("apt-get"):
        raise SlurmError(f"Slurm is not installed (apt-get install {' '.join(PACKAGES)}, as root)")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    deadline = time.monotonic() + timeout
    for cmd in (["apt-get", "update", "-q"], ["apt-get", "install", "-y", "-q", *PACKAGES]):
        try:
            out = subprocess.run(cmd, env=env, capture_output=True, text=True,
                                 timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired as err:
            raise SlurmError(f"{' '.join(cmd)} took over {timeout:.0f} s") from err
        if out.returncode != 0:
            raise SlurmError(f"{' '.join(cmd)} failed: {out.stderr.strip()[-500:]}")
    if not _have():
        raise SlurmError(f"{' '.join(PACKAGES)} installed, but a program is still missing")


def _sbin(name: str) -> str:
    return shutil.which(name) or str(Path("/usr/sbin", name))


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _environ(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/environ").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _comm(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def slurm_daemons() -> dict[int, str]:
    """Every Slurm daemon running on this host (any cluster's; a munged is no cluster, and
    ours has a socket of its own).

    Returns:
        ``{pid: program name}``.
    """
    found = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and _comm(int(entry.name)) in ("slurmctld", "slurmd", "slurmdbd"):
            found[int(entry.name)] = _comm(int(entry.name))
    return found


def _wait(ok, timeout: float, what: str, log: Optional[Path] = None, step: float = 0.5,
          pid: Optional[int] | list[int] = None) -> None:
    """Polls ``ok()`` until true; raises SlurmError with the log's tail after ``timeout`` s,
    or at once when the daemon ``pid`` has ended."""
    deadline = time.monotonic() + timeout
    died = False
    while time.monotonic() < deadline:
        if ok():
            return
        for p in [] if pid is None else [pid] if isinstance(pid, int) else pid:
            _reap(p)
            died = died or not _comm(p)
        if died:
            break
        time.sleep(step)
    tail = ""
    if log is not None and log.exists():
        tail = "\n" + "\n".join(log.read_text(errors="replace").splitlines()[-15:])
    raise SlurmError(f"{what}: {'it ended' if died else f'not within {timeout:.0f} s'}{tail}")


class LocalSlurm:
    """One node (this host, ``hostname -s``), one partition, accounting in a private MariaDB.

    Args:
        folder: where the cluster keeps everything (created).
        cpus: the node's CPUs (default: this host's, at most 2: jobs share the machine).
        margin_mb: memory left to everything else: the node has total memory minus this.
    """

    def __init__(self, folder: Path, cpus: Optional[int] = None, margin_mb: int = 2048):
        self.folder = Path(folder).resolve()
        self.cpus = cpus or min(2, os.cpu_count() or 1)
        self.margin_mb = margin_mb
        self.node = socket.gethostname().split(".")[0]
        self.conf = self.folder / "slurm.conf"

    # -- what clients need -----------------------------------------------------------------
    @property
    def env(self) -> dict[str, str]:
        """The environment that points Slurm's commands (and submitit) at this cluster."""
        return {"SLURM_CONF": str(self.conf)}

    def cmd(self, *args: str, timeout: float = 60, check: bool = True) -> str:
        """A Slurm client command against this cluster (``sinfo``, ``squeue``, ``sacct`` ...).

        Args:
            args: the program and its arguments.
            timeout: seconds it may take.
            check: raise SlurmError when it fails.

        Returns:
            Its standard output.
        """
        out = subprocess.run(list(args), env=dict(os.environ, **self.env), capture_output=True,
                             text=True, timeout=timeout)
        if check and out.returncode != 0:
            raise SlurmError(f"{' '.join(args)}: {out.stderr.strip()}")
        return out.stdout

    # -- pids ------------------------------------------------------------------------------
    @property
    def _pidfile(self) -> Path:
        return self.folder / "pids.json"

    def pids(self) -> dict[str, int]:
        """The daemons this folder started that still live (a pid reused by another program,
        or one whose command line does not name this folder, is not ours).

        Returns:
            ``{daemon: pid}``.
        """
        try:
            saved = json.loads(self._pidfile.read_text())
        except (OSError, ValueError):
            return {}
        return {name: pid for name, pid in saved.items()
                if _comm(pid) == name and str(self.folder) in _cmdline(pid) + _environ(pid)}

    def _save(self, name: str, pid: int) -> None:
        saved = self.pids()
        saved[name] = pid
        self._pidfile.write_text(json.dumps(saved))

    def _spawn(self, name: str, cmd: list[str], user: Optional[str] = None) -> int:
        log = open(self.folder / f"{name}.out", "ab")
        # its own session: a Ctrl-C of the starting shell does not reach it; SLURM_CONF: slurmdbd
        # reads the slurmdbd.conf beside it
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=dict(os.environ, **self.env), start_new_session=True, user=user, group=user,
                                extra_groups=[] if user else None)
        log.close()
        self._save(name, proc.pid)
        return proc.pid

    # -- start -----------------------------------------------------------------------------
    def _write_configs(self) -> None:
        f = self.folder
        ports = {k: free_port() for k in ("ctld", "slurmd", "dbd", "mysql")}
        mem = _total_mb() - self.margin_mb
        if mem < 1024:
            raise SlurmError(f"{_total_mb()} MB of memory: too little for a node beside everything else")
        sock = f / "munge" / "munge.socket"
        common = ["AuthType=auth/munge", "SlurmUser=root"]
        self.conf.write_text("\n".join([
            "# a throwaway single-node cluster (tests/slurm.py)",
            "ClusterName=gne",
            f"SlurmctldHost={self.node}(127.0.0.1)",
            f"SlurmctldPort={ports['ctld']}", f"SlurmdPort={ports['slurmd']}",
            # cred_expire: a requeued job waits this long before it starts again (default 120 s)
            *common, f"AuthInfo=socket={sock},cred_expire=20", "SlurmdUser=root", "CredType=cred/munge",
            f"StateSaveLocation={f / 'state'}", f"SlurmdSpoolDir={f / 'spool'}",
            f"SlurmctldPidFile={f / 'slurmctld.pid'}", f"SlurmdPidFile={f / 'slurmd.pid'}",
            f"SlurmctldLogFile={f / 'slurmctld.log'}", f"SlurmdLogFile={f / 'slurmd.log'}",
            "ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none", "MpiDefault=none",
            "SelectType=select/cons_tres", "SelectTypeParameters=CR_CPU_Memory",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/slurmdbd",
            "AccountingStorageHost=127.0.0.1", f"AccountingStoragePort={ports['dbd']}",
            # the munge socket for slurmdbd's connections (AuthInfo is not used for them)
            f"AccountingStoragePass={sock}",
            # finished jobs leave squeue after 10 s (sacct keeps them)
            "MinJobAge=10", "ReturnToService=2", "SlurmdTimeout=120", "InactiveLimit=0",
            # SIGKILL 5 s after the SIGTERM of a scancel / requeue (submitit's jobs ignore the SIGTERM)
            "KillWait=5",
            "MailProg=/bin/true",
            f"NodeName={self.node} NodeAddr=127.0.0.1 CPUs={self.cpus} RealMemory={mem} State=UNKNOWN",
            f"PartitionName={PARTITION} Nodes={self.node} Default=YES MaxTime=INFINITE State=UP",
            ""]))
        self._dbpass = secrets.token_hex(12)
        dbd = f / "slurmdbd.conf"
        dbd.write_text("\n".join([
            *common, f"AuthInfo=socket={sock}", f"DbdHost={self.node}", "DbdAddr=127.0.0.1", f"DbdPort={ports['dbd']}",
            f"LogFile={f / 'slurmdbd.log'}", f"PidFile={f / 'slurmdbd.pid'}",
            "StorageType=accounting_storage/mysql", "StorageHost=127.0.0.1",
            f"StoragePort={ports['mysql']}", "StorageUser=slurm", f"StoragePass={self._dbpass}",
            "StorageLoc=slurm_acct_db", ""]))
        dbd.chmod(0o600)  # slurmdbd refuses a readable one: it holds the password
        self._mysql_port, self._dbd_port = ports["mysql"], ports["dbd"]

    def _start_munge(self) -> None:
        d = self.folder / "munge"
        d.mkdir(exist_ok=True)
        d.chmod(0o755)  # clients reach the socket through it; the key itself is 0400
        key = d / "munge.key"
        if not key.exists():
            subprocess.run([_sbin("mungekey"), "--create", f"--keyfile={key}"], check=True,
                           capture_output=True, timeout=60)
        shutil.chown(d, "munge", "munge")
        shutil.chown(key, "munge", "munge")
        key.chmod(0o400)
        sock = d / "munge.socket"
        pid = self._spawn("munged", [_sbin("munged"), "--foreground", f"--socket={sock}", f"--key-file={key}",
                               f"--pid-file={d / 'munged.pid'}", f"--log-file={d / 'munged.log'}",
                               f"--seed-file={d / 'munged.seed'}"], user="munge")
        _wait(sock.exists, 30, "munged did not open its socket", d / "munged.log", pid=pid)

    def _start_mariadb(self) -> None:
        data = self.folder / "mysql"
        sock = data / "mysqld.sock"  # in its own folder: it runs as the mysql user
        if not (data / "mysql").exists():
            data.mkdir(exist_ok=True)
            shutil.chown(data, "mysql", "mysql")
            out = subprocess.run(["mariadb-install-db", "--user=mysql", f"--datadir={data}",
                                  "--auth-root-authentication-method=socket", "--skip-test-db"],
                                 capture_output=True, text=True, timeout=180)
            if out.returncode != 0:
                raise SlurmError(f"mariadb-install-db failed: {out.stderr.strip()[-800:]}")
        # small buffers: the accounting database holds a few hundred rows
        pid = self._spawn("mariadbd", [_sbin("mariadbd"), "--no-defaults", "--user=mysql", f"--datadir={data}",
                                 f"--socket={sock}", "--bind-address=127.0.0.1", f"--port={self._mysql_port}",
                                 f"--pid-file={data / 'mariadbd.pid'}",
                                 "--innodb-buffer-pool-size=16M", "--skip-name-resolve"])
        sql = (f"CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY '{self._dbpass}';"
               f"ALTER USER 'slurm'@'127.0.0.1' IDENTIFIED BY '{self._dbpass}';"
               "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';")

        def ready() -> bool:
            return subprocess.run(["mariadb", f"--socket={sock}", "-e", sql], capture_output=True,
                                  timeout=30).returncode == 0
        _wait(ready, 90, "MariaDB did not answer", self.folder / "mariadbd.out", pid=pid)

    def start(self, install: bool = True, timeout: float = 180) -> "LocalSlurm":
        """Installs what is missing, writes the configuration, starts the five daemons and
        waits until the node is idle and accounting answers.

        Args:
            install: apt-get install Slurm when missing.
            timeout: seconds the daemons may take to come up (the installation has its own).

        Returns:
            self.

        Raises:
            SlurmError: it cannot be installed or started, or another Slurm runs on this host.
        """
        if os.geteuid() != 0:
            raise SlurmError("the local cluster runs its daemons as root (and munged as munge): run as root")
        if self.pids():
            raise SlurmError(f"this cluster already runs ({self.folder}): python -m tests.slurm stop first")
        others = slurm_daemons()
        if others:
            raise SlurmError("Slurm daemons already run on this host, not started here: "
                             + ", ".join(f"{n} (pid {p})" for p, n in sorted(others.items())))
        ensure_slurm(install)
        self.folder.mkdir(parents=True, exist_ok=True)
        closed = [p for p in self.folder.parents if not p.stat().st_mode & 0o001]
        if closed:
            raise SlurmError(f"munged (user munge) cannot reach {self.folder}: {closed[0]} is not searchable "
                             "by other users (choose one in the system temporary folder or the project)")
        self.folder.chmod(0o755)  # munged (user munge) reaches its socket through it
        for sub in ("state", "spool"):
            (self.folder / sub).mkdir(exist_ok=True)
        self._pidfile.write_text("{}")
        try:
            self._write_configs()
            self._start_munge()
            self._start_mariadb()
            dbd = self._spawn("slurmdbd", [_sbin("slurmdbd"), "-D"])
            # slurmctld without its accounting at start takes no TRES from it and stops
            _wait(lambda: _listens(self._dbd_port), 60, "slurmdbd did not listen", self.folder / "slurmdbd.log",
                  pid=dbd)
            ctld = self._spawn("slurmctld", [_sbin("slurmctld"), "-D", "-f", str(self.conf)])
            slurmd = self._spawn("slurmd", [_sbin("slurmd"), "-D", "-f", str(self.conf), "-N", self.node])
            _wait(lambda: self.node_state() == "idle", timeout, "the node did not become idle",
                  self.folder / "slurmctld.log", step=1, pid=[dbd, ctld, slurmd])
            _wait(lambda: "gne" in self.cmd("sacctmgr", "-n", "-P", "list", "cluster", "format=Cluster",
                                            check=False),
                  timeout, "slurmdbd did not register the cluster", self.folder / "slurmdbd.log", step=1,
                  pid=[dbd, ctld])
        except BaseException:
            self.stop()
            raise
        return self

    def node_state(self) -> str:
        """``sinfo``'s state of the node (``idle``, ``mixed``, ``down*`` ...), "" if none answers."""
        try:
            return self.cmd("sinfo", "-h", "-o", "%T", timeout=20, check=False).strip()
        except subprocess.TimeoutExpired:
            return ""

    # -- stop ------------------------------------------------------------------------------
    def stop(self, timeout: float = 30) -> None:
        """Cancels what is still queued, then ends every daemon this folder started, newest
        first (SIGTERM, SIGKILL after ``timeout`` s). Nothing else is signalled."""
        pids = self.pids()
        if "slurmctld" in pids:
            try:
                self.cmd("scancel", "--full", "-u", "root", check=False, timeout=20)
                _wait(lambda: not self.cmd("squeue", "-h", check=False, timeout=20).strip(), timeout,
                      "jobs still queued")
            except (SlurmError, subprocess.TimeoutExpired):
                pass  # the daemons go anyway; slurmd's end takes its jobs' steps with it
        for name in reversed(DAEMONS):
            pid = pids.get(name)
            if pid is None:
                continue
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                continue
            deadline = time.monotonic() + timeout
            while _comm(pid) == name and time.monotonic() < deadline:
                _reap(pid)
                time.sleep(0.2)
            if _comm(pid) == name:
                os.kill(pid, signal.SIGKILL)
            _reap(pid)
        self._pidfile.unlink(missing_ok=True)

    def status(self) -> str:
        """One line per daemon (pid or "stopped") and the node's state."""
        pids = self.pids()
        lines = [f"{n}: {'pid ' + str(pids[n]) if n in pids else 'stopped'}" for n in DAEMONS]
        if "slurmctld" in pids:
            lines.append(f"node {self.node}: {self.node_state() or 'no answer'}")
            lines.append(f"export SLURM_CONF={self.conf}")
        return "\n".join(lines)

    def __enter__(self) -> "LocalSlurm":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _listens(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _reap(pid: int) -> None:
    try:
        os.waitpid(pid, os.WNOHANG)  # a child of this process: no zombie left
    except ChildProcessError:
        pass


def _total_mb() -> int:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemTotal:"):
            return int(line.split()[1]) // 1024
    raise SlurmError("no MemTotal in /proc/meminfo")


def main(argv: Optional[list[str]] = None) -> int:
    """``python -m tests.slurm start|stop|status [--dir FOLDER]``.

    Args:
        argv: the arguments (default: the command line's).

    Returns:
        The exit status.
    """
    p = argparse.ArgumentParser(prog="python -m tests.slurm", description=__doc__.splitlines()[0])
    p.add_argument("action", choices=("start", "stop", "status"))
    p.add_argument("--dir", type=Path, default=Path(__file__).resolve().parents[1] / ".slurm")
    p.add_argument("--cpus", type=int, default=None)
    a = p.parse_args(argv)
    cluster = LocalSlurm(a.dir, cpus=a.cpus)
    try:
        if a.action == "start":
            t0 = time.monotonic()
            cluster.start()
            print(f"Slurm up in {time.monotonic() - t0:.0f} s: node {cluster.node}, {cluster.cpus} CPUs, "
                  f"partition {PARTITION}; logs in {cluster.folder}\nexport SLURM_CONF={cluster.conf}")
        elif a.action == "stop":
            cluster.stop()
            print("stopped")
        else:
            print(cluster.status())
    except SlurmError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
