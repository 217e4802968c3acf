"""A tracking server for many writers: PostgreSQL + ``mlflow server`` on this machine.

``make server`` / ``python -m gne.server start`` keeps everything in one folder (default
``<project>/.server``, git-ignored)::

    pgdata/      the PostgreSQL cluster (initdb on first use)
    run/         its unix socket and postgres.log
    artifacts/   the server's --artifacts-destination: every run's traces and checkpoints
    pg.pass      the generated password of the database user ``gne`` (mode 0600)
    mlflow.log, mlflow.pid, server.json (the tracking URI and ports)

PostgreSQL refuses to run as root: as root the cluster is run by the ``postgres`` system
user (the Debian package creates it) and ``pgdata/`` and ``run/`` belong to it. Both
servers listen on 127.0.0.1 only. The mlflow server runs in its own process group (setsid), so
``stop`` ends it with all its workers; ``pg_ctl stop -m fast`` ends PostgreSQL.
"""
from __future__ import annotations

import argparse
import glob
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

DB, USER = "mlflow", "gne"
PG_USER = "postgres"  # the system user that runs the cluster when we are root


class ServerError(RuntimeError):
    pass


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pg_bin(name: str) -> Optional[str]:
    """Path of a PostgreSQL program (PATH, else Debian's /usr/lib/postgresql/<v>/bin)."""
    found = shutil.which(name)
    if found:
        return found
    cands = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"),
                   key=lambda p: int(Path(p).parts[-3]) if Path(p).parts[-3].isdigit() else 0)
    return cands[-1] if cands else None


def ensure_postgres(install: bool = True) -> Path:
    """The folder of initdb / pg_ctl / postgres; installs Debian's ``postgresql`` package
    when missing and ``install`` (needs root and apt-get). Raises ServerError otherwise."""
    if pg_bin("initdb") and pg_bin("pg_ctl"):
        return Path(pg_bin("initdb")).resolve().parent  # type: ignore[arg-type]
    if not install:
        raise ServerError("PostgreSQL is not installed (no initdb / pg_ctl)")
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        raise ServerError("PostgreSQL is not installed and cannot be installed here (needs root "
                          "and apt-get): apt-get install postgresql")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "postgresql"]):
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise ServerError(f"{' '.join(cmd)} failed: {(r.stderr or r.stdout).strip()[-500:]}")
    if not (pg_bin("initdb") and pg_bin("pg_ctl")):
        raise ServerError("apt-get installed postgresql but initdb / pg_ctl are not found")
    return Path(pg_bin("initdb")).resolve().parent  # type: ignore[arg-type]


def _group_alive(pgid: int) -> bool:
    """Whether a process of group ``pgid`` still runs (zombies do not count: a container's
    init may never reap them)."""
    for stat in glob.glob("/proc/[0-9]*/stat"):
        try:
            with open(stat) as f:
                fields = f.read().rsplit(")", 1)[-1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def _as_pg(cmd: list[str]) -> list[str]:
    if os.geteuid() == 0:
        return ["runuser", "-u", PG_USER, "--", *cmd]
    return cmd


def _chown_pg(path: Path) -> None:
    if os.geteuid() == 0:
        import pwd

        pw = pwd.getpwnam(PG_USER)
        os.chown(path, pw.pw_uid, pw.pw_gid)


def _run(cmd: list[str], timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    kw.setdefault("cwd", "/")  # the postgres user may not enter our cwd
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    if r.returncode != 0:
        raise ServerError(f"{' '.join(cmd)} failed ({r.returncode}): "
                          f"{(r.stderr or r.stdout).strip()[-1500:]}")
    return r


class LocalServer:
    """PostgreSQL + ``mlflow server`` keeping their state in ``folder``; also a context
    manager (tests start one on free loopback ports and stop it at the end)."""

    def __init__(self, folder: Path, port: int = 5050, pg_port: int = 5433, workers: int = 2,
                 pgdata: Optional[Path] = None, auth: bool = False):
        self.folder, self.auth = Path(folder).resolve(), auth
        self.port, self.pg_port, self.workers = port, pg_port, workers
        self.pgdata = Path(pgdata).resolve() if pgdata else self.folder / "pgdata"
        self.rundir = self.folder / "run"
        self.artifacts = self.folder / "artifacts"
        self.uri = f"http://127.0.0.1:{port}"

    # -- PostgreSQL -----------------------------------------------------------------------------
    @property
    def password(self) -> str:
        return (self.folder / "pg.pass").read_text().strip()

    @property
    def backend_uri(self) -> str:
        # explicit driver: SQLAlchemy 2.1 defaults postgresql:// to psycopg 3
        return f"postgresql+psycopg2://{USER}:{self.password}@127.0.0.1:{self.pg_port}/{DB}"

    def _reachable(self) -> None:
        """As root, the postgres user must be able to enter the state folder."""
        if os.geteuid() != 0:
            return
        os.chmod(self.folder, os.stat(self.folder).st_mode | 0o011)  # enter, not list
        for path in (self.folder, self.pgdata.parent):
            if subprocess.run(["runuser", "-u", PG_USER, "--", "test", "-x", str(path)],
                              cwd="/").returncode != 0:
                raise ServerError(f"the {PG_USER} user cannot enter {path} (a parent folder is "
                                  "private): choose a state folder under a world-enterable one")

    def _init_cluster(self, bindir: Path) -> None:
        self._reachable()
        if (self.pgdata / "PG_VERSION").exists():
            return
        self.pgdata.mkdir(parents=True, exist_ok=True)
        os.chmod(self.pgdata, 0o700)
        _chown_pg(self.pgdata)
        pw = self.folder / "pg.pass"
        if not pw.exists():
            pw.write_text(secrets.token_hex(16) + "\n")
            os.chmod(pw, 0o600)
        # initdb reads the password from a file the postgres user can read: a private copy
        tmp = self.pgdata.parent / f".pwfile-{os.getpid()}"
        tmp.write_text(self.password + "\n")
        os.chmod(tmp, 0o600)
        _chown_pg(tmp)
        try:
            _run(_as_pg([str(bindir / "initdb"), "-D", str(self.pgdata), "-U", USER,
                         f"--pwfile={tmp}", "--auth-host=scram-sha-256", "--auth-local=peer",
                         "-E", "UTF8", "--locale=C", "--no-instructions"]), timeout=300)
        finally:
            tmp.unlink(missing_ok=True)

    def pg_running(self) -> bool:
        ctl = pg_bin("pg_ctl")
        if ctl is None or not (self.pgdata / "PG_VERSION").exists():
            return False
        return subprocess.run(_as_pg([ctl, "-D", str(self.pgdata), "status"]),
                              capture_output=True).returncode == 0

    def start_postgres(self, install: bool = True) -> None:
        bindir = ensure_postgres(install)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._init_cluster(bindir)
        self.rundir.mkdir(parents=True, exist_ok=True)
        _chown_pg(self.rundir)
        if not self.pg_running():
            opts = (f"-c listen_addresses=127.0.0.1 -p {self.pg_port} "
                    f"-c unix_socket_directories={self.rundir} -c max_connections=200")
            _run(_as_pg([str(bindir / "pg_ctl"), "-D", str(self.pgdata), "-l",
                         str(self.rundir / "postgres.log"), "-o", opts, "-w", "-t", "60", "start"]),
                 timeout=90)
        self._create_db()

    def _create_db(self) -> None:
        import psycopg2

        deadline = time.monotonic() + 30
        while True:
            try:
                con = psycopg2.connect(host="127.0.0.1", port=self.pg_port, user=USER,
                                       password=self.password, dbname="postgres", connect_timeout=5)
                break
            except psycopg2.OperationalError as err:
                if time.monotonic() > deadline:
                    raise ServerError(f"PostgreSQL on 127.0.0.1:{self.pg_port} refuses: {err}") from err
                time.sleep(0.5)
        try:
            con.autocommit = True
            with con.cursor() as cur:
                cur.execute("SELECT 1 FROM pg_database WHERE datname = %s", (DB,))
                if cur.fetchone() is None:
                    cur.execute(f"CREATE DATABASE {DB}")
        finally:
            con.close()

    def stop_postgres(self) -> None:
        ctl = pg_bin("pg_ctl")
        if ctl and self.pg_running():
            _run(_as_pg([ctl, "-D", str(self.pgdata), "-m", "fast", "-w", "-t", "60", "stop"]),
                 timeout=90)

    # -- mlflow server ----------------------------------------------------------------------------
    @property
    def _pidfile(self) -> Path:
        return self.folder / "mlflow.pid"

    def mlflow_pid(self) -> Optional[int]:
        try:
            pid = int(self._pidfile.read_text())
        except (OSError, ValueError):
            return None
        return pid if _group_alive(pid) else None

    def healthy(self, timeout: float = 2.0) -> bool:
        import urllib.request

        try:
            with urllib.request.urlopen(self.uri + "/health", timeout=timeout) as resp:
                return resp.status == 200
        except OSError:
            return False

    def start_mlflow(self, wait: float = 180) -> None:
        if self.mlflow_pid() is not None and self.healthy():
            return
        self.artifacts.mkdir(parents=True, exist_ok=True)
        mlflow_exe = Path(sys.executable).parent / "mlflow"
        cmd = [str(mlflow_exe) if mlflow_exe.exists() else "mlflow", "server",
               "--artifacts-destination", str(self.artifacts), "--host", "127.0.0.1",
               "--port", str(self.port), "--workers", str(self.workers)]
        # the backend URI (with its password) goes by environment, not on the command line
        # no GenAI job runner (a process of its own that gne does not use)
        extra: dict[str, str] = {}
        if self.auth:  # MLflow's basic-auth app (gne/server_auth.py)
            from gne.server_auth import AuthError, auth_env

            try:
                extra = auth_env(self.folder)
            except AuthError as err:
                raise ServerError(str(err)) from None
            cmd += ["--app-name", "basic-auth"]
        env = dict(os.environ, MLFLOW_BACKEND_STORE_URI=self.backend_uri,
                   MLFLOW_SERVER_ENABLE_JOB_EXECUTION="false", **extra)
        with open(self.folder / "mlflow.log", "ab") as logf:
            proc = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env,
                                    cwd=self.folder, start_new_session=True)
        self._pidfile.write_text(str(proc.pid))
        deadline = time.monotonic() + wait
        while not self.healthy():
            if proc.poll() is not None:
                raise ServerError(f"mlflow server exited ({proc.returncode}); see "
                                  f"{self.folder / 'mlflow.log'}:\n{self._log_tail()}")
            if time.monotonic() > deadline:
                self.stop_mlflow()
                raise ServerError(f"mlflow server did not answer on {self.uri} within {wait:.0f} s; "
                                  f"see {self.folder / 'mlflow.log'}:\n{self._log_tail()}")
            time.sleep(0.5)
        (self.folder / "server.json").write_text(json.dumps(
            {"uri": self.uri, "port": self.port, "pg_port": self.pg_port,
             "backend": f"postgresql+psycopg2://{USER}@127.0.0.1:{self.pg_port}/{DB}",
             "artifacts": str(self.artifacts)}, indent=1) + "\n")

    def _log_tail(self, n: int = 20) -> str:
        try:
            return "\n".join((self.folder / "mlflow.log").read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def stop_mlflow(self) -> None:
        pid = self.mlflow_pid()
        if pid is None:
            self._pidfile.unlink(missing_ok=True)
            return
        try:
            os.killpg(pid, signal.SIGTERM)  # the server and its uvicorn workers
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:  # reap it if it is our child
                os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                pass
            if not _group_alive(pid):
                break
            time.sleep(0.2)
        else:
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self._pidfile.unlink(missing_ok=True)

    # -- both -----------------------------------------------------------------------------------
    def start(self, install: bool = True) -> "LocalServer":
        self.start_postgres(install)
        try:
            self.start_mlflow()
        except BaseException:
            self.stop_postgres()
            raise
        return self

    def stop(self) -> None:
        try:
            self.stop_mlflow()
        finally:
            self.stop_postgres()

    def __enter__(self) -> "LocalServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def status(self) -> str:
        pid = self.mlflow_pid()
        return (f"mlflow server: {'up, pid ' + str(pid) + ', ' + self.uri if pid and self.healthy() else 'down'}\n"
                f"PostgreSQL:    {'up' if self.pg_running() else 'down'} (127.0.0.1:{self.pg_port}, "
                f"data {self.pgdata})\nartifacts:     {self.artifacts}")


def _default_folder() -> Path:
    from gne.store import project_root

    return project_root() / ".server"


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gne.server", description=__doc__.split("\n")[0])
    p.add_argument("action", choices=["start", "stop", "status"])
    p.add_argument("--dir", type=Path, default=None, help="state folder (default <project>/.server)")
    p.add_argument("--port", type=int, default=int(os.environ.get("GNE_SERVER_PORT", 5050)))
    p.add_argument("--pg-port", type=int, default=int(os.environ.get("GNE_PG_PORT", 5433)))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--auth", action="store_true", help="MLflow's basic-auth app (gne/server_auth.py)")
    a = p.parse_args(argv)
    folder = a.dir or _default_folder()
    prev = folder / "server.json"
    if a.action != "start" and prev.exists():  # stop / status what was started
        info = json.loads(prev.read_text())
        a.port, a.pg_port = info["port"], info["pg_port"]
    srv = LocalServer(folder, a.port, a.pg_port, a.workers, auth=a.auth)
    try:
        if a.action == "start":
            t0 = time.perf_counter()
            srv.start()
            print(f"tracking server up in {time.perf_counter() - t0:.1f} s: tracking.uri={srv.uri}\n"
                  f"  PostgreSQL 127.0.0.1:{srv.pg_port} (data {srv.pgdata}), artifacts {srv.artifacts}\n"
                  f"  logs {folder}/mlflow.log, {srv.rundir}/postgres.log; stop: make server-stop")
        elif a.action == "stop":
            srv.stop()
            print("tracking server stopped")
        else:
            print(srv.status())
    except ServerError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
