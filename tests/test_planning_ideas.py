"""Planner knobs from the field (gne/planning/mppi.py): MPPI aggregation and iCEM's warm
start, on toy problems with known answers; their defaults are today's planners."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from gne.config import ConfigError, compose, config_hash
from gne.planning.cem import CEMConfig, CEMPlanner
from gne.planning.mppi import mppi_action, mppi_weights
from gne.planning.shooting import RandomShooting, RSConfig, trajopt
from gne.planning.values import ScoreFunction
from tests.test_cem import BOX1, Recorder, counter_step, quadratic_reward, total
from tests.test_core_model import TOTAL, policies, toy_reward, toy_step


class Fixed:
    """An explorer of fixed shooting policies (no per-row parameter)."""

    params = None

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, obs):
        return self.fn(obs)


def test_mppi_weights_vote_and_mean():
    values = torch.tensor([0.0, 1.0, 1.0, 3.0])
    w = mppi_weights(values, 1.0)
    torch.testing.assert_close(w, torch.softmax(values, 0))
    # discrete: action 0 has rows 0-2 (weights e^0 + 2e^1), action 2 row 3 (e^3): 2 wins at
    # λ = 1, 0 wins at a large λ (three votes against one)
    first = torch.tensor([0, 0, 0, 2])
    assert int(mppi_action(first, values, 1.0, 3)[0]) == 2
    assert int(mppi_action(first, values, 100.0, 3)[0]) == 0
    # continuous: the weighted mean; λ → 0 is the best row's action, λ → ∞ the plain mean
    cont = torch.tensor([[-1.0], [0.0], [0.5], [1.0]])
    a, ess = mppi_action(cont, values, 1.0, None)
    torch.testing.assert_close(a, (w.unsqueeze(-1) * cont).sum(0))
    assert a.dtype == torch.float32 and 1.0 < ess < 4.0
    torch.testing.assert_close(mppi_action(cont, values, 1e-3, None)[0], cont[3])
    torch.testing.assert_close(mppi_action(cont, values, 1e6, None)[0], cont.mean(0), atol=1e-5, rtol=0)
    # a -inf score gets no weight
    a, _ = mppi_action(cont, torch.tensor([-float("inf"), 0.0, 0.0, 0.0]), 1.0, None)
    torch.testing.assert_close(a, cont[1:].mean(0))


def test_rs_defaults_are_trajopt():
    planner = RandomShooting(RSConfig(), 7, 4, Fixed(policies), gym.spaces.Discrete(3))
    plan = planner.plan(torch.zeros(1), toy_step, toy_reward, TOTAL)
    shot = trajopt(torch.zeros(1), toy_step, toy_reward, policies, 7, 4, TOTAL)
    assert torch.equal(plan.action, shot.action) and plan.info == {"winner": shot.best}


def test_rs_mppi_votes_over_first_actions():
    # rows play i % 3 (action 2 = +1 is best): 7 rows, 3 of action 0, 2 each of 1 and 2;
    # scores -10, 0, 10: a tiny λ plays the best, a huge one the majority (0)
    space = gym.spaces.Discrete(3)
    sharp = RandomShooting(RSConfig(aggregate="mppi", temperature=0.1), 7, 4, Fixed(policies), space)
    flat = RandomShooting(RSConfig(aggregate="mppi", temperature=1e4), 7, 4, Fixed(policies), space)
    plan = sharp.plan(torch.zeros(1), toy_step, toy_reward, TOTAL)
    assert int(plan.action) == 2 and plan.info["mppi_ess"] == pytest.approx(2.0)
    assert int(flat.plan(torch.zeros(1), toy_step, toy_reward, TOTAL).action) == 0


def test_rs_keep_best_replays_the_last_best_rollout_shifted():
    n, L = 5, 4
    rng = torch.Generator().manual_seed(0)

    def random_rows(obs):
        return torch.randint(3, (obs.shape[0],), generator=rng)

    planner = RandomShooting(RSConfig(keep_best=True), n, L, Fixed(random_rows), gym.spaces.Discrete(3))
    rec = Recorder(toy_step)
    first = planner.plan(torch.zeros(1), rec, toy_reward, TOTAL)
    seqs = torch.stack(rec.actions, 1)  # [n, L]
    best = seqs[int(first.info["winner"])]
    assert first.info["winner_kept"] == 0.0  # nothing to keep at the first decision
    rec.actions.clear()
    second = planner.plan(torch.zeros(1), rec, toy_reward, TOTAL)
    seqs2 = torch.stack(rec.actions, 1)
    assert torch.equal(seqs2[-1, :L - 1], best[1:])  # the last row replays it
    assert second.info["winner_kept"] == float(second.info["winner"] == n - 1)


def test_rs_keep_best_is_kept_when_nothing_beats_it():
    # the best of decision 1, shifted, is the only row that plays +1 for the first steps at
    # decision 2 (the others play 0): it wins
    n, L = 4, 5
    calls = {"k": 0}

    def rows(obs):
        calls["k"] += 1
        out = torch.ones(obs.shape[0], dtype=torch.long)  # 0 movement
        if calls["k"] <= L:  # decision 1: row 0 plays +1
            out[0] = 2
        return out

    planner = RandomShooting(RSConfig(keep_best=True), n, L, Fixed(rows), gym.spaces.Discrete(3))
    assert planner.plan(torch.zeros(1), toy_step, toy_reward, TOTAL).info["winner"] == 0
    plan = planner.plan(torch.zeros(1), toy_step, toy_reward, TOTAL)
    assert plan.info["winner"] == n - 1 and plan.info["winner_kept"] == 1.0 and int(plan.action) == 2


@pytest.mark.parametrize("discrete", [False, True])
def test_cem_keep_best_seeds_the_first_iteration(discrete):
    n, L = 30, 6
    space = gym.spaces.Discrete(3) if discrete else BOX1
    reward = (lambda o, a, x: (a == 2).float()) if discrete else quadratic_reward
    cem = CEMPlanner(CEMConfig(iterations=2, keep_best=True), n, L, None, space)
    torch.manual_seed(0)
    rec = Recorder(counter_step)
    cem.plan(torch.zeros(1), rec, reward, total)
    best = cem._best.clone()
    rec2 = Recorder(counter_step)
    plan = cem.plan(torch.zeros(1), rec2, reward, total)
    assert torch.equal(rec2.sequences(L)[0, -1, :L - 1], best[1:])
    assert "winner_kept" in plan.info


def test_cem_mppi_averages_over_every_candidate():
    n, L = 50, 3
    torch.manual_seed(0)
    cem = CEMPlanner(CEMConfig(iterations=2, aggregate="mppi", temperature=0.05), n, L, None, BOX1)
    rec = Recorder(counter_step)
    scores = []

    @ScoreFunction

    def score(rewards, last_obs):
        scores.append(rewards.sum(-1))
        return scores[-1]

    plan = cem.plan(torch.zeros(1), rec, quadratic_reward, score)
    firsts = rec.sequences(L)[:, :, 0].reshape(-1, 1)
    want, _ = mppi_action(firsts, torch.cat(scores), 0.05, None)
    torch.testing.assert_close(plan.action, want)
    assert -1.0 <= float(plan.action) <= 1.0 and plan.info["mppi_ess"] >= 1.0


def test_knobs_are_checked_and_stay_out_of_the_hash_at_their_defaults():
    with pytest.raises(ConfigError, match="planner.aggregate='vote'"):
        RSConfig(aggregate="vote").check()
    with pytest.raises(ConfigError, match="planner.temperature must be > 0"):
        CEMConfig(temperature=0.0).check()
    for base in [("planner=rs",), ("planner=cem",), ("explorer=heating", "value=bootstrap", "planner=rs")]:
        h = config_hash(compose(*base))
        same = ("planner.aggregate=best", "planner.temperature=1.0", "planner.keep_best=false")
        assert config_hash(compose(*base, *same)) == h
        assert config_hash(compose(*base, "planner.aggregate=mppi")) != h
        assert config_hash(compose(*base, "planner.keep_best=true")) != h


def test_box_mppi_action_keeps_the_dtype_of_float64_spaces():
    space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
    cem = CEMPlanner(CEMConfig(iterations=1, aggregate="mppi"), 20, 2, None, space)
    torch.manual_seed(0)
    plan = cem.plan(torch.zeros(1), counter_step, lambda o, a, x: -(a[:, 0] ** 2), total)
    assert plan.action.dtype == torch.float64
