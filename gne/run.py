"""``python -m gne.run [overrides]``: one run per (config, seed), tracked in MLflow.

The runner group says what a run executes (``iterated``: ITERATEDMBRL; ``model_free``: the
guide's algorithm on the real system). ``-m seed=0-4`` sweeps seeds 0..4 (rewritten to
Hydra's ``range(0,5)``; ``seed=range(5)`` and ``seed=0,1,2`` work as usual). A FINISHED run
with the same config and seed is reused; an interrupted one resumes from its last finished
episode.

This module composes and validates: it imports Hydra and the schemas, not torch or MLflow,
so that bad input is refused in a second, before any folder or store is made (the sweep
callback validates, :func:`gne.sweep.refuse_bad_config`); the run itself is :mod:`gne.job`.
"""
from __future__ import annotations

import os
import sys
from typing import Optional

import hydra
from omegaconf import DictConfig

from gne.cli import cli
from gne.config import register, validate
from gne.errors import JobKilled
from gne.process import current_run_id, mark_sweep_process, stopped, sweep_stopped
from gne.seeds import expand_seed_ranges

register()


def run(cfg: DictConfig) -> float:
    """Validate, then run (or reuse, or resume) one seed (:func:`gne.job.run_seed`); returns
    its MAR.

    Everything that can be refused is checked before anything is written: the config here,
    then the bricks against the system, the reward's shape, the store.
    """
    c = validate(cfg)
    signum = sweep_stopped()
    if signum is not None:  # a job that a stopped sweep had queued
        raise JobKilled(f"not started: the sweep was stopped by signal {signum}")
    from gne.job import run_seed  # torch, MLflow and the bricks: only for a valid config

    return run_seed(c)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    return run(cfg)


def normalize_argv(argv: list[str]) -> list[str]:
    """Expand seed ranges and put ``-m``/``--multirun`` first: argparse refuses overrides
    after the flag once the positional overrides were consumed (``a=1 -m seed=0-4``)."""
    args = expand_seed_ranges(argv[1:])
    flags = [a for a in args if a in ("-m", "--multirun")]
    return [argv[0], *flags, *[a for a in args if a not in ("-m", "--multirun")]]


def main() -> None:
    """The command: a config error is one line (:func:`~gne.cli.cli`); a stop (SIGTERM to
    this process, Ctrl-C) ends the running seed KILLED, starts no further job of the sweep,
    prints one line and exits 128 + the signal (``HYDRA_FULL_ERROR=1``: the traceback)."""
    sys.argv = normalize_argv(sys.argv)
    mark_sweep_process()  # before Hydra launches a job: a worker's SIGTERM stops its job only
    try:
        cli(_hydra_main)()  # bad input: one line naming the key (HYDRA_FULL_ERROR=1: the traceback)
    except KeyboardInterrupt as exc:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        line, status = stopped(exc, current_run_id())
        print(line, file=sys.stderr, flush=True)
        sys.exit(status)


if __name__ == "__main__":
    main()
