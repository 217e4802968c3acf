"""Finding and reading runs: the runs of a config hash, what to reuse or resume, metrics
read back as the last value logged per step (a resumed run logs an episode twice)."""
from __future__ import annotations

from typing import NamedTuple, Optional

from mlflow.entities import Run
from mlflow.tracking import MlflowClient

from gne.store.location import store_client
from gne.store.owners import live_owner

CHECKPOINT = "checkpoint/state.pt"


def find_runs(uri: str, experiment: str, chash: str) -> list[Run]:
    """Runs of this exact config (and seed), newest first."""
    client = store_client(uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return []
    return client.search_runs([exp.experiment_id], f"tags.`gne.config_hash` = '{chash}'",
                              order_by=["attributes.start_time DESC"])


def has_checkpoint(client: MlflowClient, run_id: str) -> bool:
    """Whether the run holds a resumable checkpoint artifact."""
    return any(f.path == CHECKPOINT for f in client.list_artifacts(run_id, "checkpoint"))


def previous_runs(uri: str, experiment: str, chash: str) -> tuple[Optional[Run], Optional[Run]]:
    """(the newest FINISHED run of this config and seed, the newest unfinished one with a
    checkpoint or with a live owner): what ``gne.run`` reuses, and what it resumes (a run
    with a live owner is returned so that resuming it is refused, see :func:`live_owner`)."""
    client = store_client(uri)
    finished, resumable = None, None
    for run in find_runs(uri, experiment, chash):
        if run.info.status == "FINISHED":
            finished = finished or run
        elif resumable is None and (live_owner(run) is not None
                                    or has_checkpoint(client, run.info.run_id)):
            resumable = run
    return finished, resumable


def last_per_step(client: MlflowClient, run_id: str, key: str) -> dict[int, float]:
    """Metric ``key`` of a run by step, the value logged last where a resumed run logged a
    step twice."""
    by_step: dict[int, float] = {}
    for m in sorted(client.get_metric_history(run_id, key), key=lambda m: (m.step, m.timestamp)):
        by_step[m.step] = m.value
    return by_step


class Cost(NamedTuple):
    """What a run cost (NaN: not recorded)."""

    wall_min: float  # its episodes' summed wall minutes
    decision_ms: float  # mean ``decision_ms`` over the learning episodes (τ ≥ 1)
    cpu_min: float  # its episodes' summed CPU minutes (``episode_cpu_seconds``)


def run_cost(client: MlflowClient, run: Run) -> Cost:
    """The wall minutes, decision milliseconds and CPU minutes of a run's work.

    All read the last value logged per episode, so an episode a resumed run played again
    counts once. The minutes are the sum of its episodes' ``episode_seconds``, so a run
    interrupted and resumed later does not count the time it lay stopped; a run without them
    (older stores) counts start to end. The CPU minutes are the process's own
    (``episode_cpu_seconds``): at threads=1 what the run cost where other runs shared the
    cores, which its wall minutes are not."""
    info = run.info
    per_episode = last_per_step(client, info.run_id, "episode_seconds")
    if per_episode:
        wall = sum(per_episode.values()) / 60
    else:
        wall = (info.end_time - info.start_time) / 60e3 if info.end_time else float("nan")
    ms = [v for step, v in last_per_step(client, info.run_id, "decision_ms").items() if step > 0]
    cpu = last_per_step(client, info.run_id, "episode_cpu_seconds")
    return Cost(wall, sum(ms) / len(ms) if ms else float("nan"),
                sum(cpu.values()) / 60 if cpu else float("nan"))


def mean_rewards(client: MlflowClient, run_id: str) -> list[float]:
    """The per-episode ``mean_reward`` of a run, τ = 0..N (the last value logged per step)."""
    by_step = last_per_step(client, run_id, "mean_reward")
    return [by_step[k] for k in sorted(by_step)]
