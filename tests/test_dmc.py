"""One system: any dm_control suite task through the generic wrapper, any gymnasium env
without a torch reward, the reward learned from the traces so far in the loop."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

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
    """The fields a system gained (task, reward_model) are out of the hash at their default."""
    assert config_hash(compose("env=acrobot")) == "f257d9501eb11990"
    assert config_hash(compose("env=cartpole")) == "dcf5c4a92f029f4f"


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


def test_the_learned_reward_in_the_loop_scores_rollouts_the_traces_keep_the_envs(monkeypatch):
    """Refitted at each LEARN; one batched call per imagined step for all n rollouts; the
    traces' rewards are the suite's own."""
    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.loop import episode_seed, iterated_mbrl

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
