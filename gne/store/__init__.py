"""The MLflow store: one run per (config, seed), its traces and checkpoints as artifacts.

- :mod:`~gne.store.location`: where the store is, fail-fast checks, preparing it;
- :mod:`~gne.store.owners`: one writer per run (owners and heartbeats);
- :mod:`~gne.store.runs`: finding runs and reading their metrics back;
- :mod:`~gne.store.recorder`: :class:`Recorder`, which writes a run;
- :mod:`~gne.store.resume`: loading an unfinished run's checkpoint and traces;
- :mod:`~gne.store.lifecycle`: heartbeats while a run works, KILLED / FAILED / FINISHED;
- :mod:`~gne.store.archive`: the run archive committed with the repository.

The store imports nothing of the report or the sweep; they import it.
"""
from gne.store.location import check_store, prepare_store, project_root, resolve_uri, safe_uri, store_client
from gne.store.owners import Owner, live_owner
from gne.store.recorder import Recorder
from gne.store.runs import CHECKPOINT, Cost, find_runs, last_per_step, mean_rewards, previous_runs, run_cost

__all__ = ["CHECKPOINT", "Cost", "Owner", "Recorder", "check_store", "find_runs", "last_per_step", "live_owner",
           "mean_rewards", "prepare_store", "previous_runs", "project_root", "resolve_uri", "run_cost", "safe_uri",
           "store_client"]
