"""Provenance of a run: the code (git commit, dirty flag), the command, the versions.

Recorded as MLflow's own source tags where MLflow has one (``mlflow.source.git.commit``,
``mlflow.source.git.branch``, ``mlflow.source.git.dirty``, ``mlflow.source.git.repoURL``,
``mlflow.source.name`` = the command that reproduces the run, ``mlflow.source.type``,
``mlflow.user``) and as ``gne.version.<package>`` / ``gne.host`` otherwise. ``gne.host.cpu``
and ``gne.host.cpu_capability`` (torch's kernel ISA: AVX2, AVX512, ...) say on what hardware:
float kernels differ across CPU models, so a run remade elsewhere may drift from its record
in the last bits, and an RL run then takes another path. A dirty tree's
``git diff HEAD`` is logged as the artifact ``provenance/git_diff.patch``.
"""
from __future__ import annotations

import functools
import getpass
import shlex
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Optional

PACKAGES = ("gne", "torch", "stable-baselines3", "gymnasium", "dm-control", "mlflow",
            "hydra-core", "numpy")
MAX_DIFF = 1 << 20  # bytes of `git diff` kept


def _git(root: Path, *args: str) -> Optional[str]:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@functools.lru_cache(maxsize=None)
def git_info(root: str) -> dict[str, str]:
    """Commit, branch, dirty flag, remote of the checkout at ``root`` ({} outside git).
    Cached per process: the code a process runs is the code it imported."""
    r = Path(root)
    commit = _git(r, "rev-parse", "HEAD")
    if not commit:
        return {}
    info = {"mlflow.source.git.commit": commit,
            "mlflow.source.git.dirty": "true" if _git(r, "status", "--porcelain",
                                                       "--untracked-files=no") else "false"}
    branch = _git(r, "rev-parse", "--abbrev-ref", "HEAD")
    if branch and branch != "HEAD":
        info["mlflow.source.git.branch"] = branch
    remote = _git(r, "config", "--get", "remote.origin.url")
    if remote:
        info["mlflow.source.git.repoURL"] = remote
    return info


def git_diff(root: str) -> Optional[str]:
    """``git diff HEAD`` of a dirty tree (tracked files), at most :data:`MAX_DIFF` bytes."""
    diff = _git(Path(root), "diff", "HEAD")
    return diff[:MAX_DIFF] if diff else None


def versions() -> dict[str, str]:
    out = {}
    for pkg in PACKAGES:
        try:
            out[f"gne.version.{pkg}"] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[f"gne.version.{pkg}"] = "not installed"
    out["gne.version.python"] = sys.version.split()[0]
    return out


def job_overrides() -> Optional[list[str]]:
    """The overrides of the running Hydra job (a sweep job's own, seed included), else None."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
    except (ImportError, ValueError):
        return None
    return [str(o).replace("\\:", ":") for o in hc.overrides.task]  # Hydra escapes ':' in sweeps


def command() -> str:
    """The command line that reproduces this run: under Hydra ``python -m gne.run`` with the
    job's own overrides (one job of a sweep, not the sweep), else this process's argv."""
    overrides = job_overrides()
    if overrides is not None:
        return shlex.join(["python", "-m", "gne.run", *overrides])
    argv = list(sys.argv)
    if argv and argv[0].endswith(("gne/run.py", "gne\\run.py")):
        return shlex.join(["python", "-m", "gne.run", *argv[1:]])
    return shlex.join(["python", *argv])


@functools.lru_cache(maxsize=1)
def cpu() -> dict[str, str]:
    """The CPU's model name and torch's CPU kernel capability (what decides float results)."""
    name = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        import platform
        name = platform.processor() or "unknown"
    import torch  # loaded by every run anyway; here only when tags are written
    return {"gne.host.cpu": name, "gne.host.cpu_capability": torch.backends.cpu.get_cpu_capability()}


def tags(root: str) -> dict[str, str]:
    """Every provenance tag of a run started now by this process."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "unknown"
    out = {"mlflow.source.type": "LOCAL", "mlflow.source.name": command()[:5000],
           "mlflow.user": user, "gne.host": socket.gethostname()}
    out.update(cpu())
    out.update(git_info(root))
    out.update(versions())
    return out
