"""The engineer's campaign: a system file, logged live tests, gne.fit, the actor as an MLflow
pyfunc model, served by ``mlflow models serve`` to a plant that knows nothing of gne.

Run as a script, this file is that plant: gymnasium's Acrobot stepped by its own loop,
asking an HTTP endpoint (or a uniform draw) for each action, writing its episode as Parquet.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

OBS = ["cos1", "sin1", "cos2", "sin2", "dtheta1", "dtheta2"]
DECISION = ["winner_param", "predicted_return", "deadline_hit", "planned_steps", "decision_ms"]


# -- the plant: gymnasium, pandas and urllib only ------------------------------------------------
def plant_reward(obs) -> float:
    """The engineer's own reward, from the observation the action led to."""
    c1, s1, c2, s2 = (float(v) for v in obs[:4])
    return 2.0 - c1 - (c1 * c2 - s1 * s2)


def ask(url: str, obs, seed=None, timeout: float = 30.0) -> dict:
    body = {"dataframe_split": {"columns": OBS, "data": [[float(v) for v in obs]]}}
    if seed is not None:
        body["params"] = {"seed": seed}
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout) as resp:
        return json.loads(resp.read())["predictions"][0]


def play(url: str, out: str, episode: str, seed: int, T: int) -> None:
    """One live test of T steps; ``url`` empty: uniform random actions (the first test)."""
    import gymnasium as gym
    import numpy as np
    import pandas as pd

    env = gym.make("Acrobot-v1", max_episode_steps=T + 1)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows = []
    for t in range(T):
        row = {"episode": episode, "t": t, **dict(zip(OBS, map(float, obs), strict=True))}
        if url:
            decision = ask(url, obs, seed=seed if t == 0 else None)
            row.update({k: decision[k] for k in ["torque", *DECISION, *("predicted_" + n for n in OBS)]})
        else:
            row["torque"] = int(rng.integers(3))
        obs, _, _, _, _ = env.step(int(row["torque"]))  # termination ignored: fixed-length tests
        row["reward"] = plant_reward(obs)
        rows.append(row)
    rows.append({"episode": episode, "t": T, **dict(zip(OBS, map(float, obs), strict=True))})
    pd.DataFrame(rows).to_parquet(out, index=False)


if __name__ == "__main__":
    url_, out_, episode_, seed_, T_ = sys.argv[1:6]
    play(url_, out_, episode_, int(seed_), int(T_))
    sys.exit(0)

# -- the tests -------------------------------------------------------------------------------------
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["budget.n=16", "budget.L=4", "guide.steps_per_episode=600", "guide.learning_starts=200",
         "guide.n_envs=4", "guide.horizon=20", "model.patience=5", "model.lr_drops=0"]


def fit_config(*overrides: str):
    from hydra import compose, initialize_config_dir

    from gne.fit import validate

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return validate(compose("fit", overrides=list(overrides)))


def system_cfg(name: str = "acrobot"):
    from gne.systems.spec import system_config

    return system_config(str(ROOT / "conf" / "system" / f"{name}.yaml"))


def write_random_logs(folder: Path, episodes: int, T: int) -> None:
    for e in range(episodes):
        play("", str(folder / f"live{e}.parquet"), str(e), e, T)


def test_system_file_alone():
    from gne.errors import ConfigError
    from gne.systems.spec import spec_system, system_config

    system = spec_system(system_cfg())
    assert (system.obs_dim, system.act_dim, system.discrete, system.n_actions) == (6, 3, True, 3)
    assert system.env.observation_space.high[5] == pytest.approx(9 * math.pi)
    with pytest.raises(RuntimeError, match="cannot step it"):
        system.reset(seed=0)
    base = {"name": "p", "observations": [{"name": "x"}], "actions": {"low": [-1.0], "high": [1.0],
                                                                     "names": ["u"]}, "T": 10}
    with pytest.raises(ConfigError, match="system.reward"):
        system_config(base)
    with pytest.raises(ConfigError, match="system.actions has both n and low/high"):
        system_config({**base, "reward": "logged", "actions": {"n": 3, "low": [0.0], "high": [1.0]}})
    box = spec_system(system_config({**base, "reward": "gne.systems.cartpole:reward"}))
    assert (box.obs_dim, box.act_dim, box.discrete) == (1, 1, False)


def test_logs_round_trip_and_each_bad_input(tmp_path):
    from gne.logs import LogError, read_logs
    from gne.systems.acrobot import reward

    write_random_logs(tmp_path, 2, 30)
    logs = read_logs(str(tmp_path / "live*.parquet"), system_cfg(), reward)
    assert [tr.T for tr in logs.traces] == [30, 30] and logs.rows == 62 and len(logs.sha256) == 64
    df = pd.read_parquet(tmp_path / "live0.parquet")
    assert np.allclose(logs.traces[0].obs, df[OBS].to_numpy(np.float32))
    assert np.array_equal(logs.traces[0].actions, df["torque"].to_numpy()[:-1].astype(np.int64))
    assert np.allclose(logs.traces[0].rewards, df["reward"].to_numpy()[:-1], atol=1e-5)

    bad = {
        "missing column 'dtheta2'": lambda d: d.drop(columns="dtheta2"),
        "unknown column 'pressure'": lambda d: d.assign(pressure=1.0),
        "row 6 column 'sin1': nan": lambda d: d.assign(sin1=d.sin1.where(d.index != 5, np.nan)),
        "row 4 column 'dtheta1': inf": lambda d: d.assign(dtheta1=d.dtheta1.where(d.index != 3, np.inf)),
        "row 8 column 'torque': action 3 is outside": lambda d: d.assign(
            torque=d.torque.where(d.index != 7, 3)),
        "row 10 column 't': t jumps from 8 to 10": lambda d: d.drop(index=9),
        "row 11 column 't': t repeats": lambda d: d.assign(t=d.t.where(d.index != 10, 9)),
        "row 32 column 'episode': episode 'b' has 1 step": lambda d: pd.concat(
            [d, d.iloc[:1].assign(episode="b")], ignore_index=True),
        "row 3 column 'reward': logged reward": lambda d: d.assign(
            reward=d.reward.where(d.index != 2, d.reward + 0.5)),
    }
    for expected, change in bad.items():
        path = tmp_path / "bad.csv"
        change(df.copy()).to_csv(path, index=False)
        with pytest.raises(LogError) as err:
            read_logs(str(path), system_cfg(), reward)
        assert str(path) in str(err.value) and expected in str(err.value), str(err.value)
        assert "\n" not in str(err.value)


def test_box_actions_are_read_and_checked(tmp_path):
    from gne.logs import LogError, read_logs
    from gne.systems.spec import system_config

    cfg = system_config({"name": "cart", "T": 5, "reward": "logged",
                         "observations": [{"name": "x"}, {"name": "v", "low": -2.0, "high": 2.0}],
                         "actions": {"low": [-1.0, 0.0], "high": [1.0, 5.0], "names": ["force", "valve"]}})
    df = pd.DataFrame({"episode": ["e"] * 4, "t": [3, 4, 5, 6], "x": [0.0, 0.1, 0.2, 0.3], "v": [0.0, 1.0, 1.5, 1.0],
                       "force": [0.5, -1.0, 1.0, np.nan], "valve": [0.0, 2.5, 5.0, np.nan],
                       "reward": [1.0, 0.5, 0.25, np.nan]})
    df.to_csv(tmp_path / "ok.csv", index=False)
    (tr,) = read_logs(str(tmp_path / "ok.csv"), cfg).traces
    assert tr.actions.shape == (3, 2) and tr.actions[1].tolist() == [-1.0, 2.5]
    assert tr.rewards.tolist() == [1, 0.5, 0.25]
    for change, why in [(dict(valve=[0.0, 5.5, 5.0, np.nan]), "row 2 column 'valve': action 5.5 is outside the "
                                                                   "declared box [0.0, 5.0]"),
                        (dict(v=[0.0, 1.0, 2.5, 1.0]), "row 3 column 'v': 2.5 is outside the declared bounds"),
                        (dict(reward=[1.0, np.nan, 0.25, np.nan]), "row 2 column 'reward': nan")]:
        df.assign(**change).to_csv(tmp_path / "bad.csv", index=False)
        with pytest.raises(LogError, match=re.escape(why)):
            read_logs(str(tmp_path / "bad.csv"), cfg)


def test_logged_reward_is_fitted_from_the_logs(tmp_path):
    from gne.logs import read_logs
    from gne.systems.acrobot import reward
    from gne.systems.reward import QuadraticReward
    from gne.traces import transitions

    write_random_logs(tmp_path, 2, 50)
    cfg = system_cfg()
    cfg.reward = "logged"
    logs = read_logs(str(tmp_path / "*.parquet"), cfg)
    s, a, s2 = transitions(logs.traces)
    r = np.concatenate([tr.rewards for tr in logs.traces])
    learned = QuadraticReward(3)
    assert learned.fit(s, a, s2, r) < 1e-3  # the height is quadratic in (cos, sin)
    probe = torch.as_tensor(s2[:7])
    assert torch.allclose(learned(torch.as_tensor(s[:7]), torch.as_tensor(a[:7]), probe),
                          reward(None, None, probe), atol=1e-3)


def test_trajopt_with_a_deadline_is_trajopt_until_it_passes():
    from gne.explorers.random import Pi0
    from gne.planning.shooting import trajopt
    from gne.planning.values import ScoreFunction, total_reward
    from gne.systems.acrobot import dynamics, reward
    from gne.systems.spec import spec_system

    space = spec_system(system_cfg()).env.action_space
    s = torch.zeros(6)
    s[0] = s[2] = 1.0

    @ScoreFunction

    def score(rewards, last):
        return total_reward(rewards)

    torch.manual_seed(3)
    full = trajopt(s, dynamics, reward, Pi0(space), 64, 6, score)
    torch.manual_seed(3)
    ours = trajopt(s, dynamics, reward, Pi0(space), 64, 6, score, deadline=time.perf_counter() + 1e3)
    assert (int(ours.action), ours.best, ours.steps, full.steps) == (int(full.action), full.best, 6, 6)
    assert torch.equal(ours.values, full.values)
    cut = trajopt(s, dynamics, reward, Pi0(space), 64, 6, score, deadline=time.perf_counter())
    assert cut.steps == 1 and cut.second is not None
    assert torch.equal(cut.second[cut.best], dynamics(s.reshape(1, -1), cut.action.reshape(1))[0])


def test_fit_records_a_run_whose_actor_reproduces_the_fitted_policy(tmp_path):
    """The logged actor, loaded through mlflow.pyfunc, takes the in-loop policy's actions
    for the same seed and states; bad input is refused with the reason."""
    import mlflow
    from mlflow.exceptions import MlflowException

    from gne.fitting import fit
    from gne.logs import LogError
    from gne.seeds import seed_everything

    write_random_logs(tmp_path, 3, 40)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    pd.read_parquet(tmp_path / "live0.parquet").assign(torque=7).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(LogError, match="column 'torque': action 7 is outside"):
        fit(fit_config(f"logs={tmp_path}/*.*", f"tracking.uri={uri}", *SMALL))
    assert not (tmp_path / "mlflow.db").exists()  # refused before the store is touched
    (tmp_path / "bad.csv").unlink()
    res = fit(fit_config(f"logs={tmp_path}/live*.parquet", f"tracking.uri={uri}", "registered_model_name=plant",
                         *SMALL))
    client = mlflow.MlflowClient(tracking_uri=uri)
    (version,) = client.search_model_versions("name='plant'")
    assert version.run_id == res.run_id and "held-out errors: one_step_rmse/cos1" in version.description
    run = client.get_run(res.run_id)
    assert run.data.tags["gne.logs_sha256"] == res.logs.sha256
    assert run.data.tags["gne.agent"] == "DQN(n=16,L=4)-Guide&Explore"
    m = run.data.metrics
    assert (m["episodes"], m["rows"], m["transitions"], m["holdout_episodes"]) == (3, 123, 120, 1)
    assert all(m[f"one_step_rmse/{n}"] < m[f"step4_rmse/{n}"] + 1e-6 for n in ("cos1", "dtheta2"))
    assert m["fit/fit_epochs"] >= 1

    states = res.logs.traces[2].obs[:5]
    seed_everything(11)
    expected = [res.policy(s)[0] for s in states]
    mlflow.set_tracking_uri(uri)
    actor = mlflow.pyfunc.load_model(res.actor_uri)
    assert actor.metadata.get_input_schema().input_names() == OBS
    out = actor.predict(pd.DataFrame(states.astype(np.float64), columns=OBS), params={"seed": 11})
    assert out["torque"].tolist() == expected
    assert out["planned_steps"].tolist() == [4] * 5 and not out["deadline_hit"].any()
    assert np.isfinite(out["predicted_return"]).all() and (out["winner_param"] > 0).all()
    one = pd.DataFrame(states[:1].astype(np.float64), columns=OBS)
    with torch.inference_mode():
        nxt = res.model.step(torch.as_tensor(states[:1]), torch.as_tensor([expected[0]]))[0].numpy()
    assert np.allclose(out[[f"predicted_{n}" for n in OBS]].to_numpy()[0], nxt, atol=1e-5)

    for frame, why in [(one.drop(columns="sin2"), "missing inputs ['sin2']"),
                       (one.assign(cos1=np.nan), "column 'cos1' is nan"),
                       (one.assign(cos1=3.0), "outside the declared bounds [-1.0, 1.0]")]:
        with pytest.raises(MlflowException, match=re.escape(why)):
            actor.predict(frame)
    with pytest.raises(MlflowException, match="deadline_ms must be > 0"):
        actor.predict(one, params={"deadline_ms": 0.0})

    from gne.report.model import model_report

    md = model_report(res.actor_uri, tmp_path / "twin", uri).read_text()
    assert "| dtheta2 | " in md and "4-step RMSE" in md
    assert (tmp_path / "twin.live2.2.png").stat().st_size > 10_000


def _serve(actor_uri: str, uri: str, log: Path):
    """``python -m gne.serve.http`` of the actor on 127.0.0.1 (gne.serve.local)."""
    from gne.serve.local import serve  # here, not above: the plant (this file run as a script) needs no mlflow

    return serve(actor_uri, uri, log)


def _stop(proc) -> None:
    from gne.serve.local import stop

    stop(proc)


@pytest.mark.slow
def test_campaign_two_rounds_over_http(tmp_path):
    """Round 0: the plant plays random actions. Each round: gne.fit on every log so far, the
    actor served by MLflow's server, the plant plays it over HTTP and logs each decision; the
    next fit reads that log as it is."""
    T = 40
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    logs = tmp_path / "logs"
    logs.mkdir()
    write_random_logs(logs, 2, T)
    env = {**os.environ, "MUJOCO_GL": "disable"}
    previous: list[str] = []  # round 2 continues round 1's model and guide, as the loop would
    for rnd in (1, 2):
        fit = subprocess.run([sys.executable, "-m", "gne.fit", f"logs={logs}/*.parquet", f"tracking.uri={uri}",
                              f"hydra.run.dir={tmp_path}/hydra{rnd}", *previous, *SMALL],
                             capture_output=True, text=True, env=env, timeout=600)
        assert fit.returncode == 0, fit.stderr[-3000:]
        out = json.loads(fit.stdout[fit.stdout.index("{"):])
        assert out["episodes"] == rnd + 1 and out["actor"].endswith("/actor")
        previous = [f"previous={out['actor']}"]
        server, url = _serve(out["actor"], uri, tmp_path / f"serve{rnd}.log")
        try:
            played = subprocess.run([sys.executable, __file__, url, str(logs / f"live{rnd + 1}.parquet"),
                                     f"r{rnd}", str(100 + rnd), str(T)],
                                    capture_output=True, text=True, timeout=300)
            assert played.returncode == 0, played.stderr[-3000:]
            bad = urllib.request.Request(url, method="POST", headers={"Content-Type": "application/json"},
                                         data=json.dumps({"dataframe_split": {"columns": OBS[:5],
                                                                              "data": [[1, 0, 1, 0, 0]]}}).encode())
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(bad, timeout=30)
            assert err.value.code == 400 and "missing observable(s) ['dtheta2']" in err.value.read().decode()
        finally:
            _stop(server)
        log = pd.read_parquet(logs / f"live{rnd + 1}.parquet")
        assert len(log) == T + 1 and log["planned_steps"].iloc[:-1].eq(4).all()
        assert log["predicted_return"].iloc[:-1].notna().all()
    final = subprocess.run([sys.executable, "-m", "gne.fit", f"logs={logs}/*.parquet", f"tracking.uri={uri}",
                            f"hydra.run.dir={tmp_path}/hydra3", "log_actor=false", *previous, *SMALL],
                           capture_output=True, text=True, env=env, timeout=600)
    assert final.returncode == 0, final.stderr[-3000:]
    assert json.loads(final.stdout[final.stdout.index("{"):])["episodes"] == 4


# every planner / value knob away from its default, on an ensemble; π0 rollouts, so that
# each knob changes these actions (tests/test_serve_knobs.py checks that it does); the plain
# rollout (keep_best and κ do not combine with Acrobot's default compiled one)
KNOBS = ["explorer=random", "value=total", "planner=rs", "planner.aggregate=mppi", "planner.temperature=0.05",
         "planner.keep_best=true", "value.kappa=0.5", "model=ensemble", "model.members=2",
         "model.member.patience=5", "model.member.lr_drops=0"]


@pytest.mark.parametrize("knobs", [["explorer=heating", "value=bootstrap", *SMALL[-2:]], KNOBS],
                         ids=["default", "mppi-keep_best-kappa-ensemble"])
def test_a_loop_runs_actor_served_through_pyfunc_takes_the_loops_actions(tmp_path, knobs):
    """ITERATEDMBRL on the benchmark Acrobot, then its actor logged and loaded back through
    mlflow.pyfunc: the same seed and states give the in-loop policy's actions, whatever
    the planner and value knobs."""
    import mlflow

    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.config import compose
    from gne.loop import iterated_mbrl
    from gne.seeds import seed_everything
    from gne.serve.actor_model import log_run_actor
    from gne.systems import make_system

    c = compose("env=acrobot", "budget=smoke", *SMALL[2:-2], *knobs)
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    traces = iterated_mbrl(system, model, actor, 1, c.budget.T, c.seed)
    policy = actor.policy(model)
    states = traces[-1].obs[:6]
    seed_everything(5)
    expected = [policy(s)[0] for s in states]
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = mlflow.create_experiment("loop", artifact_location=(tmp_path / "artifacts").as_uri())
    with mlflow.start_run(experiment_id=exp):
        uri = log_run_actor(c, model, actor)
    served = mlflow.pyfunc.load_model(uri)
    names = [f"obs_{i}" for i in range(6)]
    assert served.metadata.get_input_schema().input_names() == names
    out = served.predict(pd.DataFrame(states.astype(np.float64), columns=names), params={"seed": 5})
    assert out["action"].tolist() == expected


def test_rounds_of_fits_continue_exactly_as_the_loop(tmp_path):
    """ITERATEDMBRL for two episodes, and gne.fit on its traces as logs, round 2 continuing
    round 1 (``previous=``): the same model and guide, so the same actions for the same
    seed and states."""
    import mlflow

    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.config import compose
    from gne.errors import ConfigError
    from gne.fitting import fit
    from gne.logs import write_log
    from gne.loop import iterated_mbrl
    from gne.seeds import seed_everything
    from gne.systems import make_system

    c = compose("env=acrobot", "budget=smoke", "explorer=heating", "value=bootstrap", *SMALL[2:])
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    traces = iterated_mbrl(system, model, actor, 2, c.budget.T, c.seed)
    for e, tr in enumerate(traces[:2]):
        write_log(str(tmp_path / f"ep{e}.parquet"), tr, system_cfg(), str(e))
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    common = (f"tracking.uri={uri}", "holdout=0", *SMALL)
    first = fit(fit_config(f"logs={tmp_path}/ep0.parquet", *common))
    with pytest.raises(ConfigError, match="fitted on 1 episodes; these logs hold 1"):
        fit(fit_config(f"logs={tmp_path}/ep0.parquet", f"previous={first.actor_uri}", *common))
    second = fit(fit_config(f"logs={tmp_path}/ep*.parquet", f"previous={first.actor_uri}", *common))
    for a, b in zip(model.state_dict()["net"].values(), second.model.state_dict()["net"].values(), strict=True):
        assert torch.equal(a, b)
    q_loop, q_fit = actor.guide.agent.q_net.state_dict(), second.actor.guide.agent.q_net.state_dict()
    assert all(torch.equal(q_loop[k], q_fit[k]) for k in q_loop)
    assert second.actor.guide.agent.num_timesteps == 2 * first.actor.guide.agent.num_timesteps
    states = traces[2].obs[:8]
    ours, loops = second.actor.policy(second.model), actor.policy(model)
    seed_everything(9)
    expected = [loops(s)[0] for s in states]
    seed_everything(9)
    assert [ours(s)[0] for s in states] == expected
    mlflow.set_tracking_uri(uri)
    served = mlflow.pyfunc.load_model(second.actor_uri)
    out = served.predict(pd.DataFrame(states.astype(np.float64), columns=OBS), params={"seed": 9})
    assert out["torque"].tolist() == expected


@pytest.mark.slow
def test_a_box_system_fits_and_serves(tmp_path):
    """The continuous path: the cart-pole's system file (a box action), dm_control live tests
    as CSV logs, a SAC guide, the actor through mlflow.pyfunc."""
    import mlflow

    from gne.config import compose
    from gne.explorers.random import Pi0
    from gne.fitting import fit
    from gne.logs import write_log
    from gne.systems import make_system
    from gne.traces import rollout

    plant = make_system(compose("env=cartpole").env, 40)
    for e in range(2):
        tr = rollout(Pi0(plant.env.action_space).on_system(e), plant, 40, seed=e)
        write_log(str(tmp_path / f"live{e}.csv"), tr, system_cfg("cartpole"), str(e))
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    res = fit(fit_config("system=cartpole", "guide=sac", "model=cartpole", f"logs={tmp_path}/*.csv",
                         f"tracking.uri={uri}", "budget.n=16", "budget.L=4", "guide.steps_per_episode=400",
                         "guide.n_envs=4", "guide.horizon=10", "guide.learning_starts=100",
                         "guide.buffer_size=5000", "guide.net_arch=[32,32]", "model.patience=5",
                         "model.lr_drops=0"))
    assert res.actor.name == "SAC(n=16,L=4)-Guide&Explore" and res.report["one_step_rmse/x"] >= 0
    mlflow.set_tracking_uri(uri)
    served = mlflow.pyfunc.load_model(res.actor_uri)
    names = ["x", "xdot", "cos", "sin", "thetadot"]
    out = served.predict(pd.DataFrame(res.logs.traces[0].obs[:3].astype(np.float64), columns=names))
    assert out["force"].between(-1.0, 1.0).all() and (out["planned_steps"] == 4).all()
    assert (out["winner_param"] > 0).all() and np.isfinite(out["predicted_thetadot"]).all()


def test_a_run_logs_its_actor_when_asked(make_cfg, tmp_path):
    """``tracking.log_actor=true``: the FINISHED run holds ``actor/``, an MLflow model that
    answers an observation of the system with an action; a runner with no model refuses it
    before any work."""
    import mlflow
    from mlflow.tracking import MlflowClient

    from gne.errors import ConfigError
    from gne.run import run

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    run(make_cfg("budget=smoke", "budget.N=1", "progress=false", "tracking.log_actor=true",
                 f"tracking.uri={uri}"))
    client = MlflowClient(tracking_uri=uri)
    (r,) = client.search_runs([e.experiment_id for e in client.search_experiments()])
    assert r.info.status == "FINISHED"
    mlflow.set_tracking_uri(uri)
    served = mlflow.pyfunc.load_model(f"runs:/{r.info.run_id}/actor")
    names = served.metadata.get_input_schema().input_names()
    out = served.predict(pd.DataFrame(np.zeros((1, len(names))), columns=names))
    assert out["action"].tolist()[0] in (0, 1, 2)
    # its input example is the state a test of this seed starts in (what the server shows)
    local = mlflow.artifacts.download_artifacts(f"runs:/{r.info.run_id}/actor", dst_path=str(tmp_path / "a"))
    example = mlflow.models.Model.load(local).load_input_example(local)
    assert list(example.columns) == names
    from gne.systems import make_system
    start = make_system(make_cfg("budget=smoke").env, 200).reset(0)
    np.testing.assert_allclose(example.to_numpy()[0], start, rtol=1e-6)
    with pytest.raises(ConfigError, match="tracking.log_actor"):
        run(make_cfg("budget=smoke", "runner=model_free", "guide=dqn_paper", "tracking.log_actor=true",
                     f"tracking.uri={uri}"))
