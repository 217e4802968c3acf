"""planner=cem: the cross-entropy method over open-loop sequences, on toy problems with a
known optimum, against a local random-shooting baseline at equal total budget."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from gne.bricks import PLANNERS, Plan
from gne.config import ConfigError
from gne.planning.cem import CEMConfig, CEMPlanner
from gne.planning.values import ScoreFunction

CONF = Path(__file__).resolve().parents[1] / "conf"
BOX1 = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


@ScoreFunction
def total(rewards, last_obs):
    return rewards.sum(-1)


def rollout_rewards(s, step, reward, seqs):
    """Rewards [m, L] of the sequences seqs [m, L, ...] from s."""
    m, L = seqs.shape[:2]
    obs, out = s.reshape(1, -1).expand(m, -1), torch.empty(m, L)
    for t in range(L):
        nxt = step(obs, seqs[:, t])
        out[:, t] = reward(obs, seqs[:, t], nxt)
        obs = nxt
    return out


def rs_plan(s, step, reward, score, n, L, space):
    """Random shooting (the lead's RS, in small): n uniform sequences, the best one's
    score and first action."""
    if isinstance(space, gym.spaces.Discrete):
        seqs = torch.randint(int(space.n), (n, L))
    else:
        lo, hi = torch.as_tensor(space.low), torch.as_tensor(space.high)
        seqs = lo + (hi - lo) * torch.rand(n, L, *space.shape)
    v = score(rollout_rewards(s, step, reward, seqs), None)  # the toy scores ignore last_obs
    i = int(torch.argmax(v))
    return float(v[i]), seqs[i, 0]


class Recorder:
    """Wraps a step function and keeps every batch of actions it is called with."""

    def __init__(self, step):
        self.step, self.actions = step, []

    def __call__(self, obs, act):
        self.actions.append(act.clone())
        return self.step(obs, act)

    def sequences(self, L):
        """[iterations, n, L, ...] from the recorded calls."""
        per_it = [torch.stack(self.actions[i:i + L], 1) for i in range(0, len(self.actions), L)]
        return torch.stack(per_it)


# -- toy problems ---------------------------------------------------------------------------
# A counter state t: reward -(a_t - c_t)^2 over the sequence; the optimum is a = c, score 0.
L_Q = 10
TARGET = torch.linspace(-0.8, 0.9, L_Q).reshape(L_Q, 1)


def counter_step(obs, act):
    return obs + 1


def quadratic_reward(obs, act, nxt):
    c = TARGET[obs[:, 0].long()]
    return -((act - c) ** 2).sum(-1)


# A 1-D point mass [p, v] pushed by u in [-1, 1] towards p = 2: the optimum starts at u = +1.
def mass_step(obs, act):
    dt = 0.1
    p, v = obs[:, 0], obs[:, 1]
    u = act.reshape(-1)
    return torch.stack([p + dt * v, v + dt * u], -1)


def mass_reward(obs, act, nxt):
    return -(nxt[:, 0] - 2.0) ** 2


# Discrete: reward 1 when a_t == c_t (3 actions, 3^10 = 59 049 sequences, one optimum).
CODE = torch.tensor([2, 0, 1, 1, 0, 2, 2, 1, 0, 2])


def code_reward(obs, act, nxt):
    return (act == CODE[obs[:, 0].long()]).float()


# -- CEM vs RS --------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cem_beats_rs_at_equal_budget_quadratic(seed):
    n, it = 200, 5
    cem = CEMPlanner(CEMConfig(iterations=it), n, L_Q, None, BOX1)
    s = torch.zeros(1)
    torch.manual_seed(seed)
    plan = cem.plan(s, counter_step, quadratic_reward, total)
    torch.manual_seed(seed)
    rs_best, _ = rs_plan(s, counter_step, quadratic_reward, total, it * n, L_Q, BOX1)
    assert isinstance(plan, Plan) and plan.action.shape == (1,)
    assert plan.info["best_score"] > 0.5 * rs_best  # scores are <= 0: CEM at least halves it
    assert plan.info["best_score"] > -0.1
    assert abs(float(plan.action[0]) - float(TARGET[0, 0])) < 0.2
    assert plan.info["winner_iteration"] >= 1  # later iterations found the best: CEM worked


@pytest.mark.parametrize("seed", [0, 1])
def test_cem_beats_rs_on_a_point_mass(seed):
    n, it, L = 100, 5, 20
    cem = CEMPlanner(CEMConfig(iterations=it), n, L, None, BOX1)
    s = torch.zeros(2)
    torch.manual_seed(seed)
    plan = cem.plan(s, mass_step, mass_reward, total)
    torch.manual_seed(seed)
    rs_best, _ = rs_plan(s, mass_step, mass_reward, total, it * n, L, BOX1)
    opt = float(total(rollout_rewards(s, mass_step, mass_reward, torch.ones(1, L, 1)), None))
    assert plan.info["best_score"] <= opt + 1e-4
    assert opt - plan.info["best_score"] < 0.7 * (opt - rs_best)  # CEM closes the gap more
    assert float(plan.action[0]) > 0.5  # the optimum sits on the bound: push at full force


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discrete_cem_finds_the_code(seed):
    n, it = 100, 5
    space = gym.spaces.Discrete(3)
    cem = CEMPlanner(CEMConfig(iterations=it, elites=10), n, len(CODE), None, space)
    s = torch.zeros(1)
    torch.manual_seed(seed)
    plan = cem.plan(s, counter_step, code_reward, total)
    torch.manual_seed(seed)
    rs_best, _ = rs_plan(s, counter_step, code_reward, total, it * n, len(CODE), space)
    assert plan.info["best_score"] > rs_best
    assert plan.info["best_score"] >= 9
    assert plan.action.dtype == torch.long and int(plan.action) == int(CODE[0])


# -- mechanics ----------------------------------------------------------------------------------


@pytest.mark.parametrize("discrete", [False, True])
def test_elites_are_the_top_k_and_the_best_is_played(discrete):
    """With momentum 0 the refit distribution is exactly the top-k's statistics."""
    n, L, k = 50, 10, 7
    space = gym.spaces.Discrete(3) if discrete else BOX1
    reward = code_reward if discrete else quadratic_reward
    cem = CEMPlanner(CEMConfig(iterations=1, elites=k, momentum=0.0), n, L, None, space)
    rec, scores = Recorder(counter_step), []

    @ScoreFunction

    def score(rewards, last_obs):  # a continuous tie-breaker: the top-k is one set
        scores.append(rewards.sum(-1) + 0.5 * torch.rand(rewards.shape[0]))
        return scores[-1]

    torch.manual_seed(0)
    plan = cem.plan(torch.zeros(1), rec, reward, score)
    seqs = rec.sequences(L)[0]  # [n, L, ...]
    assert len(rec.actions) == L and all(a.shape[0] == n for a in rec.actions)
    v = scores[0]
    top = torch.argsort(v, descending=True)[:k]
    assert set(torch.topk(v, k).indices.tolist()) == set(top.tolist())
    if discrete:
        freq = torch.nn.functional.one_hot(seqs[top], 3).float().mean(0)
        torch.testing.assert_close(cem._mean, freq)
    else:
        torch.testing.assert_close(cem._mean, seqs[top].mean(0))
    assert torch.equal(plan.action, seqs[int(torch.argmax(v)), 0])
    assert plan.info["winner"] == float(torch.argmax(v))


def test_best_sequence_is_kept_across_iterations():
    """A later iteration that finds nothing better does not replace the action played."""
    n, L = 40, 5
    cem = CEMPlanner(CEMConfig(iterations=3, elites=5), n, L, None, BOX1)
    rec, best = Recorder(counter_step), []

    @ScoreFunction

    def score(rewards, last_obs):
        best.append(rewards.sum(-1).max())
        return rewards.sum(-1)

    torch.manual_seed(3)
    plan = cem.plan(torch.zeros(1), rec, quadratic_reward, score)
    assert plan.info["best_score"] == pytest.approx(float(max(best)))
    it = int(plan.info["winner_iteration"])
    assert plan.info["best_score"] == pytest.approx(float(best[it]))
    assert torch.equal(plan.action, rec.sequences(L)[it, int(plan.info["winner"]), 0])


def test_actions_are_clipped_to_asymmetric_bounds():
    space = gym.spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([1.0, 3.0], np.float32))
    n, L = 300, 4
    cem = CEMPlanner(CEMConfig(iterations=3, init_std=3.0), n, L, None, space)
    rec = Recorder(lambda obs, act: obs + 1)
    torch.manual_seed(0)
    plan = cem.plan(torch.zeros(1), rec, lambda o, a, x: a.sum(-1), total)
    acts = torch.cat(rec.actions)
    lo, hi = torch.as_tensor(space.low), torch.as_tensor(space.high)
    assert acts.dtype == torch.float32 and acts.shape[1:] == (2,)
    assert bool(((acts >= lo) & (acts <= hi)).all())
    assert bool((acts == lo).any(0).all() and (acts == hi).any(0).all())  # the std reaches both
    assert bool(((plan.action >= lo) & (plan.action <= hi)).all())


@pytest.mark.parametrize("warm", [True, False])
def test_warm_start_shifts_the_mean(warm):
    """The next decision's first samples centre on the last final mean, shifted one step
    (the new last step at the centre of the range); without warm start, on the centre."""
    space = gym.spaces.Box(-1.0, 3.0, shape=(1,), dtype=np.float32)  # centre 1
    n, L = 64, 6
    seq = torch.tensor([[0.5], [2.5], [-0.5], [1.5], [0.0], [2.0]])

    def reward(obs, act, nxt):
        return -((act - seq[obs[:, 0].long()]) ** 2).sum(-1)

    torch.manual_seed(0)
    cem = CEMPlanner(CEMConfig(iterations=4, warm_start=warm), n, L, None, space)
    cem.plan(torch.zeros(1), counter_step, reward, total)
    m1 = cem._mean.clone()  # what this decision leaves for the next
    assert float(m1.std()) > 0.3  # a mean that moved towards seq, not the centre
    # the next decision, seen through a planner with a tiny std that carries m1
    probe = CEMPlanner(CEMConfig(iterations=1, init_std=1e-6, warm_start=warm), n, L, None, space)
    probe._mean = m1
    rec = Recorder(counter_step)
    probe.plan(torch.zeros(1), rec, reward, total)
    start = rec.sequences(L)[0].mean(0)  # iteration 0, mean over the n samples
    want = torch.cat([m1[1:], torch.ones(1, 1)]) if warm else torch.ones(L, 1)
    torch.testing.assert_close(start, want, atol=1e-5, rtol=0)
    # a new episode builds a new planner (PlanningActor.policy): it starts from the centre
    probe = CEMPlanner(CEMConfig(iterations=1, init_std=1e-6, warm_start=warm), n, L, None, space)
    rec = Recorder(counter_step)
    probe.plan(torch.zeros(1), rec, reward, total)
    torch.testing.assert_close(rec.sequences(L)[0].mean(0), torch.ones(L, 1), atol=1e-5, rtol=0)


def test_discrete_warm_start_and_probability_floor():
    n, L, K = 30, 4, 3
    cfg = CEMConfig(iterations=2, elites=5, momentum=0.0, min_prob=0.05)
    cem = CEMPlanner(cfg, n, L, None, gym.spaces.Discrete(K))
    torch.manual_seed(0)
    cem.plan(torch.zeros(1), counter_step, code_reward, total)
    probs = cem._mean
    torch.testing.assert_close(probs.sum(-1), torch.ones(L))
    assert bool((probs >= 0.05 - 1e-7).all())
    p0, spread = cem._initial()
    torch.testing.assert_close(p0, torch.cat([probs[1:], torch.full((1, K), 1 / K)]))


def test_every_step_is_one_batched_call():
    n, L, it = 37, 8, 4
    calls = []

    def step(obs, act):
        calls.append(obs.shape[0])
        return obs + 1

    CEMPlanner(CEMConfig(iterations=it), n, L, None, BOX1).plan(
        torch.zeros(1), step, lambda o, a, x: -a[:, 0] ** 2, total)
    assert calls == [n] * (it * L)


def test_score_receives_rewards_and_last_obs():
    """The score brick is what ranks: a bootstrap-like score on the last state wins over Σ r."""
    n, L = 100, 3
    cem = CEMPlanner(CEMConfig(iterations=3), n, L, None, BOX1)

    @ScoreFunction

    def score(rewards, last_obs):
        assert rewards.shape == (n, L) and last_obs.shape == (n, 2)
        return last_obs[:, 0]  # only where the mass ends: push forward

    torch.manual_seed(0)
    plan = cem.plan(torch.zeros(2), mass_step, lambda o, a, x: -(a[:, 0] ** 2), score)
    assert float(plan.action[0]) > 0.5


# -- config and construction ----------------------------------------------------------------------


@pytest.mark.parametrize("key,value,message", [
    ("iterations", 0, "planner.iterations must be >= 1, got 0"),
    ("elites", 0.0, "planner.elites"),
    ("elites", 2.5, "planner.elites"),
    ("elites", -1.0, "planner.elites"),
    ("init_std", 0.0, "planner.init_std must be > 0"),
    ("momentum", 1.0, "planner.momentum must be in [0, 1)"),
    ("min_std", -0.1, "planner.min_std"),
    ("min_prob", 1.0, "planner.min_prob"),
])
def test_bad_config_names_the_key(key, value, message):
    cfg = CEMConfig(**{key: value})
    with pytest.raises(ConfigError) as err:
        cfg.check()
    assert message in str(err.value)
    with pytest.raises(ConfigError):
        CEMPlanner(cfg, 10, 5, None, BOX1)


def test_construction_errors():
    with pytest.raises(ConfigError, match="planner.elites=20 asks for 20 elites out of n=10"):
        CEMPlanner(CEMConfig(elites=20), 10, 5, None, BOX1)
    with pytest.raises(ConfigError, match="bounded"):
        CEMPlanner(CEMConfig(), 10, 5, None, gym.spaces.Box(-np.inf, np.inf, shape=(1,)))
    with pytest.raises(ConfigError, match="min_prob"):
        CEMPlanner(CEMConfig(min_prob=0.4), 10, 5, None, gym.spaces.Discrete(3))
    # π0 (the random explorer the lead passes) is accepted and ignored
    CEMPlanner(CEMConfig(), 10, 5, SimpleNamespace(), BOX1)


def test_an_explorer_of_the_guide_is_refused_before_any_work():
    """CEM samples its own sequences: a guide's shooting policies would be ignored, so the
    config is refused when it is validated, not when the first planner is built."""
    from gne.config import compose

    with pytest.raises(ConfigError, match="planner=cem samples its own action sequences .* it takes "
                                          "explorer=random, got explorer=heating"):
        compose("planner=cem", "explorer=heating")
    assert compose("planner=cem", "explorer=random").planner.kind == "cem"


def test_elite_fraction_and_count():
    assert CEMPlanner(CEMConfig(elites=0.1), 500, 5, None, BOX1).k == 50
    assert CEMPlanner(CEMConfig(elites=0.001), 500, 5, None, BOX1).k == 1
    assert CEMPlanner(CEMConfig(elites=50), 500, 5, None, BOX1).k == 50


def test_registry_name_and_yaml():
    assert PLANNERS.get(CEMConfig()) is CEMPlanner
    assert CEMPlanner.agent_name(CEMConfig(), 500, 20, None, None) == "CEMActor(n=500,L=20,i=5)"
    node = OmegaConf.load(CONF / "planner" / "cem.yaml")
    assert list(node.defaults) == ["base_cem", "_self_"]
    body = OmegaConf.masked_copy(node, [k for k in node if k != "defaults"])
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(CEMConfig), body))
    assert isinstance(cfg, CEMConfig) and cfg.iterations == 5
    cfg.check()
