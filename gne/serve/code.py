"""The user's code a logged actor needs, packaged with it (MLflow's ``code_paths``).

A system file names its reward as ``module:function``; a brick's config may come from a
module of the user's. Those that are neither gne's nor an installed distribution's (the
user's own files, found on ``sys.path`` when ``gne.fit`` runs, e.g. its working folder)
are copied into the model's ``code/`` folder, which MLflow's loader puts on ``sys.path``
before the actor loads: the model serves from any folder.
"""
from __future__ import annotations

import importlib.util
import sys
import sysconfig
from dataclasses import is_dataclass
from pathlib import Path

from gne.serve.decide import DeployConfig
from gne.systems.spec import LOGGED

# where installed distributions and the standard library live: their modules are not copied
_INSTALLED = {Path(p).resolve() for key in ("purelib", "platlib", "stdlib", "platstdlib")
              if (p := sysconfig.get_paths().get(key))}


def _modules(cfg: DeployConfig) -> set[str]:
    """The modules a deployed config refers to: its reward's and its bricks' config classes'."""
    names = set()
    reward = cfg.system.reward
    if reward != LOGGED and ":" in reward:
        names.add(reward.split(":", 1)[0])
    names.update(type(value).__module__ for value in vars(cfg).values() if is_dataclass(value))
    return names


def _installed(path: Path) -> bool:
    return any(path.is_relative_to(root) for root in _INSTALLED)


def user_code_paths(cfg: DeployConfig) -> list[str]:
    """The files and packages of the user's modules a deployed config needs.

    Args:
        cfg: a :class:`~gne.serve.decide.DeployConfig`.
    Returns:
        paths for ``mlflow.pyfunc.log_model(code_paths=...)``: a top-level module's file,
        or a package's folder (its top-level package); none for gne, the standard library or
        an installed distribution.
    """
    out: set[str] = set()
    for name in sorted(_modules(cfg)):
        top = name.split(".")[0]
        if top == "gne" or top in sys.stdlib_module_names or top == "__main__":
            continue
        spec = importlib.util.find_spec(top)
        if spec is None:
            continue  # the reward check has said so already
        if spec.submodule_search_locations:
            path = Path(next(iter(spec.submodule_search_locations))).resolve()
        elif spec.origin and spec.origin not in ("built-in", "frozen"):
            path = Path(spec.origin).resolve()
        else:
            continue
        if not _installed(path):
            out.add(str(path))
    return sorted(out)


__all__ = ["user_code_paths"]
