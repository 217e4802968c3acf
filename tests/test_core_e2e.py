"""A tiny end-to-end run into a real temporary MLflow store: record, reuse, the CLI.

Resume and determinism are checked for every brick in tests/test_contracts.py."""
import numpy as np
import pytest

from gne.run import run
from gne.store import mean_rewards
from gne.traces import Trace
from tests.helpers import gne, store_runs


def test_smoke_run_records_every_episode(make_cfg, store):
    mar = run(make_cfg("budget=smoke", f"tracking.uri={store}"))
    client, runs = store_runs(store)
    assert len(runs) == 1
    r = runs[0]
    assert r.info.status == "FINISHED"
    assert r.data.tags["gne.agent"] == "RSActor(n=16,L=4)"
    assert r.data.tags["gne.env"] == "acrobot" and r.data.tags["gne.seed"] == "0"
    assert r.data.params["budget.n"] == "16"
    mr = mean_rewards(client, r.info.run_id)
    assert len(mr) == 3 + 1  # N + 1 points, τ = 0 the random episode
    assert mar == pytest.approx(mr[-1])
    arts = {a.path for a in client.list_artifacts(r.info.run_id, "traces")}
    assert arts == {f"traces/episode_{t:03d}.npz" for t in range(4)}
    # same config and seed: the finished run is reused, not rerun
    assert run(make_cfg("budget=smoke", f"tracking.uri={store}")) == pytest.approx(mar)
    assert len(store_runs(store)[1]) == 1


def test_cli_multirun_seed_range(store, tmp_path):
    out = gne("env=acrobot", "budget=smoke", "budget.N=1", f"tracking.uri={store}",
              f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0-2")
    assert out.returncode == 0, out.stderr[-2000:]
    client, runs = store_runs(store)
    assert sorted(r.data.tags["gne.seed"] for r in runs) == ["0", "1", "2"]
    assert all(len(mean_rewards(client, r.info.run_id)) == 2 for r in runs)
    # the log lines name a run as the UI does: its label, the overrides that set it apart
    label = runs[0].data.tags["gne.label"]
    assert label == "RSActor(n=16,L=4) [budget=smoke budget.N=1]"
    logged = out.stdout + out.stderr
    assert all(f"[acrobot {label} seed={s}] {what}" in logged
               for s in range(3) for what in ("episode 1/1", "done: MAR"))


GE = ("budget=smoke", "explorer=heating", "value=bootstrap", "guide.steps_per_episode=600",
      "guide.learning_starts=200", "guide.n_envs=4", "guide.horizon=20")


def test_guide_and_explore_records_the_winning_temperature(make_cfg, store, tmp_path):
    run(make_cfg(*GE, f"tracking.uri={store}"))
    client, (r,) = store_runs(store)
    assert r.data.tags["gne.agent"] == "DQN(n=16,L=4)-Guide&Explore"
    assert r.data.tags["gne.value"] == "bootstrap" and r.data.params["guide.gamma"] == "0.95"
    assert len(client.get_metric_history(r.info.run_id, "winner_param_median")) == 3
    # every episode's cost: wall and CPU seconds, the CPU within the wall (one torch thread)
    wall, cpu = (sorted((m.step, m.value) for m in client.get_metric_history(r.info.run_id, k))
                 for k in ("episode_seconds", "episode_cpu_seconds"))
    assert [s for s, _ in cpu] == [0, 1, 2, 3] and all(0 < c for _, c in cpu)
    assert sum(c for _, c in cpu) <= sum(w for _, w in wall) * 1.5  # (threads of BLAS / GC slack)
    path = client.download_artifacts(r.info.run_id, "traces/episode_002.npz", str(tmp_path))
    tr = Trace.load(path)
    assert tr.info["winner"].shape == (40,) and tr.info["winner_param"].shape == (40,)
    assert np.all(tr.info["winner_param"] > 0)


def test_model_free_dqn_logs_every_real_episode(make_cfg, store):
    run(make_cfg("budget=smoke", "runner=model_free", "guide=dqn_paper", "guide.learning_starts=50",
                 f"tracking.uri={store}"))
    client, (r,) = store_runs(store)
    assert r.data.tags["gne.agent"] == "DQN" and r.info.status == "FINISHED"
    assert len(mean_rewards(client, r.info.run_id)) == 3 + 1
    arts = {a.path for a in client.list_artifacts(r.info.run_id, "traces")}
    assert len(arts) == 4  # and the checkpoint a killed run resumes from (test_contracts)
    assert [a.path for a in client.list_artifacts(r.info.run_id, "checkpoint")] == ["checkpoint/state.pt"]
