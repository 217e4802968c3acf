"""One system: any dm_control suite task through the generic wrapper, any gymnasium env
without a torch reward, the reward learned from the traces so far in the loop."""
from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from gne.config import ConfigError, RewardModelConfig, compose, config_hash  # noqa: E402
from gne.systems import make_system  # noqa: E402
from gne.systems.dmc import DMCEnv  # noqa: E402
from gne.systems.reward import MLPReward, QuadraticReward  # noqa: E402

TASKS = ["pendulum/swingup", "reacher/easy", "cheetah/run"]
# a loop of seconds: the smoke budget, shorter episodes, a shorter reward fit
QUICK = ("budget=smoke", "budget.T=20", "env.reward_model.steps=100", "progress=false")


def _suite(task: str, seed: int):
    from dm_control import suite

    domain, name = task.split("/")
    return suite.load(domain, name, task_kwargs={"time_limit": float("inf"), "random": seed})


@pytest.mark.parametrize("task", TASKS)
def test_any_suite_task_is_the_suites_own(task):
    """Observation = the suite's dict flattened in its order, actions = its bounds, rewards
    = its rewards, the seed fixes the start state."""
    env = gym.make("gne.systems.dmc:DMC-v0", task=task, max_episode_steps=1001)
    ref = _suite(task, seed=7)
    spec = ref.action_spec()
    np.testing.assert_array_equal(env.action_space.low, np.broadcast_to(spec.minimum, spec.shape))
    np.testing.assert_array_equal(env.action_space.high, np.broadcast_to(spec.maximum, spec.shape))
    width = sum(int(np.prod(s.shape)) for s in ref.observation_spec().values())
    assert env.observation_space.shape == (width,)
    obs, _ = env.reset(seed=7)
    flat = lambda o: np.concatenate([np.asarray(v, np.float32).reshape(-1) for v in o.values()])  # noqa: E731
    np.testing.assert_array_equal(obs, flat(ref.reset().observation))
    assert obs.dtype == np.float32
    rng = np.random.default_rng(0)
    for _ in range(15):
        a = rng.uniform(-1.5, 1.5, size=spec.shape).astype(np.float32)  # outside the bounds too: clipped
        o, r, terminated, truncated, _ = env.step(a)
        ts = ref.step(np.clip(a.astype(np.float64), spec.minimum, spec.maximum))
        np.testing.assert_array_equal(o, flat(ts.observation))
        assert r == float(ts.reward) and not terminated and not truncated
    np.testing.assert_array_equal(env.reset(seed=7)[0], obs)
    env.close()


def test_the_suites_time_limit_is_off():
    env = DMCEnv("pendulum/swingup")
    env.reset(seed=0)
    for _ in range(1001):  # the suite's episode is 1000 steps: T decides here
        _, _, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
        assert not (terminated or truncated)


def test_cartpole_is_the_generic_wrapper_in_the_papers_order():
    from gne.systems.cartpole import CartpoleSwingupEnv

    paper, generic = CartpoleSwingupEnv(), DMCEnv("cartpole/swingup")
    o, g = paper.reset(seed=3)[0], generic.reset(seed=3)[0]
    for _ in range(5):
        np.testing.assert_array_equal(o, g[[0, 3, 1, 2, 4]])  # [x, ẋ, cos, sin, θ̇] of [x, cos, sin, ẋ, θ̇]
        o, g = paper.step(np.full(1, 0.7, np.float32))[0], generic.step(np.full(1, 0.7, np.float32))[0]


def test_a_task_that_is_not_the_suites_is_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"env.task='pendulum/swing' is not a dm_control suite task .*"
                                          r"pendulum's tasks: pendulum/swingup") as err:
        make_system(compose("env=dmc", "env.task=pendulum/swing").env, 10)
    assert "\n" not in str(err.value)


def test_a_reward_model_beside_a_known_reward_is_refused():
    acrobot = compose("env=acrobot").env
    acrobot.reward_model = RewardModelConfig()
    with pytest.raises(ConfigError, match="env.reward_model learns a logged reward: it needs env.reward=logged"):
        acrobot.check()
    with pytest.raises(ConfigError, match=r"env.reward_model.kind must be one of mlp\|quadratic"):
        compose("env=dmc", "env.reward_model.kind=cubic")


def test_the_benchmark_systems_keep_their_config_hash():
    """The fields a system gained (task, reward_model) are out of the hash at their default
    (at the paper's model and planner, which the archived runs were made with)."""
    assert config_hash(compose("env=acrobot", "model=acrobot", "planner=rs")) == "f257d9501eb11990"
    assert config_hash(compose("env=cartpole", "model=cartpole")) == "dcf5c4a92f029f4f"


# -- the learned reward ----------------------------------------------------------------------


def _cartpole_states(rng: np.random.Generator, n: int):
    """Cartpole transitions over the whole state space, scored by the suite's exact reward."""
    from gne.systems.cartpole import reward

    th = rng.uniform(-np.pi, np.pi, n)
    nxt = np.stack([rng.uniform(-2, 2, n), rng.normal(0, 2, n), np.cos(th), np.sin(th), rng.normal(0, 5, n)],
                   1).astype(np.float32)
    act = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    obs = nxt + rng.normal(0, 0.05, nxt.shape).astype(np.float32)
    r = reward(torch.as_tensor(obs), torch.as_tensor(act), torch.as_tensor(nxt)).numpy()
    return obs, act, nxt, r


def test_the_mlp_reward_learns_a_product_of_tolerances_the_quadratic_cannot():
    rng = np.random.default_rng(0)
    train, test = _cartpole_states(rng, 1000), _cartpole_states(rng, 1000)
    probe = [torch.as_tensor(v) for v in test[:3]]
    mlp = MLPReward(None, 11, RewardModelConfig(steps=600))
    before = torch.get_rng_state()
    mlp.fit(*train, seed=0)
    assert torch.equal(torch.get_rng_state(), before)  # its own seed: the other bricks' draws are untouched
    quad = QuadraticReward(None)
    quad.fit(*train)
    rmse = {name: float(np.sqrt(((m(*probe).numpy() - test[3]) ** 2).mean())) for name, m in
            [("mlp", mlp), ("quadratic", quad)]}
    assert rmse["mlp"] < 0.04 < rmse["quadratic"], rmse  # the reward's spread: 0.21
    again = MLPReward(None, 11, RewardModelConfig(steps=600))
    again.fit(*train, seed=0)  # afresh from the seed: the same reward, so a resumed run refits it
    assert torch.equal(again(*probe), mlp(*probe))
    loaded = MLPReward(None, 11, RewardModelConfig(steps=600))
    loaded.load_state_dict(mlp.state_dict())
    assert torch.equal(loaded(*probe), mlp(*probe))
    # rollouts on another device (meta stands for CUDA): the reward follows them
    moved = mlp(*(v.to("meta") for v in probe))
    assert moved.device.type == "meta" and moved.shape == (1000,)


def test_the_learned_reward_in_the_loop_scores_rollouts_the_traces_keep_the_envs(monkeypatch):
    """Refitted at each LEARN; one batched call per imagined step for all n rollouts; the
    traces' rewards are the suite's own."""
    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.loop import iterated_mbrl
    from gne.seeds import episode_seed

    c = compose("env=dmc", "env.task=reacher/easy", *QUICK, "budget.N=1")
    system = make_system(c.env, c.budget.T)
    assert isinstance(system.learned, MLPReward) and system.obs_dim == 6 and system.act_dim == 2
    shapes: list[tuple[int, ...]] = []
    real_call = MLPReward.__call__

    def counting(self, obs, act, nxt):
        shapes.append(tuple(nxt.shape))
        return real_call(self, obs, act, nxt)

    monkeypatch.setattr(MLPReward, "__call__", counting)
    stats: list[dict] = []
    traces = iterated_mbrl(system, MODELS.make(c.model, system), make_actor(c, system), c.budget.N,
                           c.budget.T, c.seed, on_episode=lambda tau, tr, st: stats.append(st))
    assert np.isfinite(stats[1]["reward_fit_rmse"])  # fitted on τ = 0's trace before the live test
    # the planner's calls: the n rollouts at once, L of them per decision
    assert shapes.count((c.budget.n, 6)) == c.budget.T * c.budget.L
    replay = DMCEnv("reacher/easy")
    replay.reset(seed=episode_seed(c.seed, 1))
    logged = [replay.step(a)[1] for a in traces[1].actions]
    np.testing.assert_array_equal(traces[1].rewards, np.asarray(logged, np.float32))


# -- by config alone, through gne.run --------------------------------------------------------


def test_a_suite_task_runs_by_config_and_a_killed_run_resumes_exactly(make_cfg, new_store, monkeypatch):
    """RSActor on pendulum/swingup: the reward refitted from the seed at each episode, so a
    run killed in its third episode resumes to the uninterrupted run's numbers."""
    from gne.run import run
    from gne.store import Recorder, mean_rewards
    from tests.helpers import store_runs

    overrides = ("env=dmc", "env.task=pendulum/swingup", *QUICK, "budget.N=2")
    ref_uri, uri = new_store("ref.db"), new_store("k.db")
    run(make_cfg(*overrides, f"tracking.uri={ref_uri}"))
    client, (ref,) = store_runs(ref_uri)
    reference = mean_rewards(client, ref.info.run_id)
    assert ref.info.status == "FINISHED" and len(reference) == 2 + 1
    assert ref.data.tags["gne.agent"] == "RSActor(n=16,L=4)" and "reward_fit_rmse" in ref.data.metrics
    real_episode, recorded = Recorder.episode, itertools.count(1)

    def stop_at_the_third(self, *args, **kwargs):  # the operator stops the third live test
        return real_episode(self, *args, **kwargs) if next(recorded) < 3 else sys.exit("stopped")

    monkeypatch.setattr(Recorder, "episode", stop_at_the_third)
    with pytest.raises(SystemExit):
        run(make_cfg(*overrides, f"tracking.uri={uri}"))
    monkeypatch.setattr(Recorder, "episode", real_episode)
    assert store_runs(uri)[1][0].info.status == "KILLED"
    run(make_cfg(*overrides, f"tracking.uri={uri}"))
    client, (done,) = store_runs(uri)
    assert done.info.status == "FINISHED" and mean_rewards(client, done.info.run_id) == reference


def test_guide_and_explore_on_a_suite_task(make_cfg, store):
    from gne.guides.sac import SACGuide
    from gne.run import run
    from gne.store import mean_rewards
    from tests.helpers import store_runs

    guide = tuple(o for o in SACGuide.SMOKE if o.startswith("guide."))
    run(make_cfg("env=dmc", "env.task=reacher/easy", "explorer=heating", "value=bootstrap", *QUICK, *guide,
                 f"tracking.uri={store}"))
    client, (r,) = store_runs(store)
    assert r.info.status == "FINISHED" and r.data.tags["gne.agent"] == "SAC(n=16,L=4)-Guide&Explore"
    assert len(mean_rewards(client, r.info.run_id)) == 3 + 1


def test_a_gymnasium_env_without_a_torch_reward_runs_and_serves_its_learned_reward(make_cfg, store, tmp_path):
    """Pendulum-v1: the traces keep gymnasium's rewards; the logged actor carries the learned
    reward and plans with it when served."""
    import mlflow
    import pandas as pd

    from gne.run import run
    from gne.seeds import episode_seed
    from gne.serve.actor_model import load_logged_actor
    from gne.serve.decide import Decider
    from gne.store import mean_rewards
    from gne.traces import Trace
    from tests.helpers import store_runs

    run(make_cfg("env=gym", *QUICK, "budget.N=1", "tracking.log_actor=true", f"tracking.uri={store}"))
    client, (r,) = store_runs(store)
    assert r.info.status == "FINISHED"
    env = gym.make("Pendulum-v1", max_episode_steps=21)
    env.reset(seed=episode_seed(0, 0))
    first = Trace.load(Path(client.download_artifacts(r.info.run_id, "traces", str(tmp_path))) / "episode_000.npz")
    logged = [env.step(a)[1] for a in first.actions]
    np.testing.assert_allclose(first.rewards, np.asarray(logged, np.float32), rtol=1e-6)
    assert mean_rewards(client, r.info.run_id)[0] == pytest.approx(float(first.rewards.mean()), rel=1e-6)
    blob = load_logged_actor(f"runs:/{r.info.run_id}/actor", store)
    assert blob["config"].system.reward == "logged" and blob["state"]["reward"] is not None
    decider = Decider(blob["config"], blob["state"])
    assert isinstance(decider.system.learned, MLPReward)
    mlflow.set_tracking_uri(store)
    served = mlflow.pyfunc.load_model(f"runs:/{r.info.run_id}/actor")
    names = served.metadata.get_input_schema().input_names()
    out = served.predict(pd.DataFrame([[1.0, 0.0, 0.0]], columns=names))
    assert -2.0 <= float(out["action_0"].tolist()[0]) <= 2.0


def test_the_fit_reads_the_loops_description_of_a_system():
    """A loop system as the fit's file (what its served actor is built from): the same
    spaces, the same logged reward and reward model; a system file learns with an MLP too."""
    from gne.serve.decide import system_of_env
    from gne.systems.spec import spec_system, system_config

    env = compose("env=dmc", "env.task=cheetah/run").env
    loop = make_system(env, 50)
    described = system_of_env(env, 50)
    assert (described.name, described.reward, described.reward_model) == ("cheetah/run", "logged", env.reward_model)
    fit = spec_system(described)
    assert (fit.obs_dim, fit.act_dim) == (loop.obs_dim, loop.act_dim) == (17, 6)
    np.testing.assert_array_equal(fit.env.action_space.low, loop.env.action_space.low)
    assert isinstance(fit.learned, MLPReward) and isinstance(loop.learned, MLPReward)
    quadratic = system_config({"name": "plant", "observations": [{"name": "x"}, {"name": "v"}],
                               "actions": {"n": 3}, "T": 10, "reward": "logged"})
    assert isinstance(spec_system(quadratic).learned, QuadraticReward)  # no reward_model: the fit's default
    with pytest.raises(ConfigError, match="system.reward_model learns a logged reward"):
        system_config({**OmegaConf.to_container(OmegaConf.structured(quadratic)),
                       "reward": "gne.systems.acrobot:reward", "reward_model": {"kind": "mlp"}})
