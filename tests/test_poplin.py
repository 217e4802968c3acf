"""planner=poplin: G&E's proposals refined by CEM over action sequences (POPLIN-A), on the
real model and guide bricks (untrained: the planner's arithmetic does not need them good)
and on a toy problem where refining must help."""
from __future__ import annotations

import gymnasium as gym
import pytest
import torch

from gne.actors import agent_name, make_actor
from gne.bricks import EXPLORERS, MODELS
from gne.config import ConfigError, compose
from gne.explorers.random import Pi0
from gne.planning.poplin import POPLINConfig, POPLINPlanner, split
from gne.planning.shooting import trajopt
from gne.seeds import seed_everything
from gne.systems import make_system
from gne.traces import rollout
from tests.test_cem import L_Q, TARGET, counter_step, quadratic_reward, total

GE = ("explorer=heating", "value=bootstrap", "planner=poplin", "budget=smoke", "guide.n_envs=4")
# a guide with its network made and (nearly) untrained: the planner's arithmetic needs no good one
QUICK = {"acrobot": ("guide.steps_per_episode=0",),
         "cartpole": ("guide.steps_per_episode=8", "guide.learning_starts=100", "guide.horizon=2",
                      "guide.buffer_size=1000", "guide.net_arch=[32,32]")}


class Counted:
    """A real model's step that counts the rows it steps (one imagined transition each)."""

    def __init__(self, model):
        self.model, self.rows, self.calls = model, 0, 0

    def __call__(self, obs, act):
        self.rows += obs.shape[0]
        self.calls += 1
        return self.model.step(obs, act)


@pytest.fixture(scope="module", params=["acrobot", "cartpole"])
def bricks(request):
    """(config, system, model, actor) of G&E+POPLIN on a discrete (DQN) and a Box (SAC) system."""
    c = compose(f"env={request.param}", *GE, *QUICK[request.param])
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    actor.update(model, [rollout(Pi0(system.env.action_space).on_system(0), system, c.budget.T, 0)])
    return c, system, model, actor


def planner_of(c, system, actor, *, n=None, **knobs):
    n = n or c.budget.n
    space = system.env.action_space
    explorer = EXPLORERS.make(c.explorer, space, n, actor.guide)
    cfg = POPLINConfig(**{**{k: getattr(c.planner, k) for k in ("iterations", "fraction", "elites")}, **knobs})
    return POPLINPlanner(cfg, n, c.budget.L, explorer, space)


def decide(planner, system, model, actor, s, step=None):
    return planner.plan(torch.as_tensor(s), step or model.step, system.reward, actor.score,
                        spread=model.disagreement)


def states(system, k=4):
    obs, _ = system.env.reset(seed=3)
    system.env.action_space.seed(3)
    out = [obs]
    for _ in range(k - 1):
        obs = system.env.step(system.env.action_space.sample())[0]
        out.append(obs)
    return out


def test_agent_name_and_the_budget_split(bricks):
    c, system, *_ = bricks
    guide = "DQN" if system.discrete else "SAC"
    assert agent_name(c) == f"{guide}(n=16,L=4)-Guide&Explore+POPLIN(i=2)"
    assert agent_name(compose("planner=poplin")) == "RSActor(n=100,L=10)+POPLIN(i=2)"
    assert split(POPLINConfig(), 100) == (50, [25, 25])
    assert split(POPLINConfig(iterations=3, fraction=0.3), 100) == (30, [24, 23, 23])
    assert split(POPLINConfig(fraction=1.0, samples=7), 16) == (16, [7, 7])


def test_the_model_steps_n_times_L_rows_per_decision(bricks):
    c, system, model, actor = bricks
    n, L = c.budget.n, c.budget.L
    for knobs, rows in [({}, n * L), ({"iterations": 3, "fraction": 0.25}, n * L),
                        ({"fraction": 1.0, "samples": 5}, (n + 2 * 5) * L)]:
        planner = planner_of(c, system, actor, **knobs)
        for s in states(system, 2):
            step = Counted(model)
            plan = decide(planner, system, model, actor, s, step)
            assert (step.rows, step.calls) == (rows, (1 + planner.cfg.iterations) * L), knobs
            space = system.env.action_space
            assert space.contains(plan.action.numpy().astype(space.dtype)) if not system.discrete \
                else 0 <= int(plan.action) < space.n


def test_same_seed_same_decisions(bricks):
    c, system, model, actor = bricks

    def episode():
        seed_everything(11)
        planner = planner_of(c, system, actor, keep_best=True)
        plans = [decide(planner, system, model, actor, s) for s in states(system)]
        return [p.action.tolist() for p in plans], [p.info for p in plans]

    first, again = episode(), episode()
    assert first == again
    info = first[1][0]
    assert set(info) == {"winner", "winner_iteration", "best_score", "proposal_score", "winner_param",
                         "winner_kept"}
    assert info["best_score"] >= info["proposal_score"]


class Scores:
    """A score that keeps what it returned: one [m] tensor per iteration of a decision."""

    def __init__(self, score):
        self.score, self.seen, self.wants_spread = score, [], score.wants_spread

    def __call__(self, rewards, last_obs, spread=None):
        v = self.score(rewards, last_obs) if spread is None else self.score(rewards, last_obs, spread)
        self.seen.append(v.clone())
        return v


def test_iteration_0_is_rs_and_the_winner_is_the_best_of_every_iteration(bricks):
    """At fraction=1 the proposals are planner=rs's n rollouts (TRAJOPT), drawn from the
    same RNG state: POPLIN's proposal score is RS's best, and its winner is the best-scored
    candidate of all iterations, so refining never lowers it."""
    c, system, model, actor = bricks
    poplin = planner_of(c, system, actor, fraction=1.0, samples=c.budget.n)
    for k, s in enumerate(states(system, 6)):
        seed_everything(k)
        shot = trajopt(torch.as_tensor(s), model.step, system.reward, poplin.explorer, c.budget.n, c.budget.L,
                       actor.score, spread=model.disagreement)
        seed_everything(k)
        score = Scores(actor.score)
        plan = poplin.plan(torch.as_tensor(s), model.step, system.reward, score, spread=model.disagreement)
        assert len(score.seen) == 1 + poplin.cfg.iterations and torch.equal(score.seen[0], shot.values)
        assert plan.info["proposal_score"] == float(shot.values.max())
        assert plan.info["best_score"] == float(torch.cat(score.seen).max()) >= plan.info["proposal_score"]
        it, i = int(plan.info["winner_iteration"]), int(plan.info["winner"])
        assert float(score.seen[it][i]) == plan.info["best_score"]
        assert plan.info["winner_param"] == float(poplin.explorer.params[shot.best])
        if it == 0:
            assert torch.equal(plan.action, shot.action) and i == shot.best


class Fixed:
    """Shooting policies that all play ``value`` (continuous) or action ``value`` (discrete),
    or ``fn(obs)``."""

    params = None

    def __init__(self, value, fn=None):
        self.value, self.fn = value, fn

    def __call__(self, obs):
        return self.fn(obs) if self.fn else self.value.expand(obs.shape[0], *self.value.shape).clone()


def test_refining_finds_what_the_proposals_miss():
    """Counter toy (reward −(a_t − c_t)², optimum a = c): proposals that all play 0 score
    −Σc²; CEM from them (min_std keeps a spread) finds sequences nearer c."""
    box = gym.spaces.Box(-1.0, 1.0, shape=(1,))
    torch.manual_seed(0)
    planner = POPLINPlanner(POPLINConfig(iterations=3, fraction=0.25, min_std=0.3), 64, L_Q,
                            Fixed(torch.zeros(1)), box)
    plan = planner.plan(torch.zeros(1), counter_step, quadratic_reward, total)
    assert plan.info["proposal_score"] == pytest.approx(-float((TARGET ** 2).sum()))
    assert plan.info["winner_iteration"] > 0 and plan.info["best_score"] > plan.info["proposal_score"] + 1
    # proposals already at the optimum: every refined sequence scores less, the proposal is played
    planner = POPLINPlanner(POPLINConfig(iterations=3, fraction=0.25, min_std=0.3), 64, L_Q,
                            Fixed(None, lambda obs: TARGET[obs[:, 0].long()]), box)
    plan = planner.plan(torch.zeros(1), counter_step, quadratic_reward, total)
    assert plan.info["winner_iteration"] == 0 and plan.info["best_score"] == plan.info["proposal_score"] == 0
    assert torch.equal(plan.action, TARGET[0])
    # discrete: actions 0..2 move by −1, 0, +1 (the toy of test_core_model); proposals all stay
    from tests.test_core_model import toy_reward, toy_step
    planner = POPLINPlanner(POPLINConfig(min_prob=0.2), 20, 4, Fixed(torch.tensor(1)), gym.spaces.Discrete(3))
    plan = planner.plan(torch.zeros(1), toy_step, toy_reward, total)
    assert plan.info["proposal_score"] == 0.0 and plan.info["best_score"] > 0 and plan.info["winner_iteration"] > 0


def test_the_served_actor_plans_as_the_loop(bricks):
    """gne.serve's Decider builds the episode's planner from the registry and calls its
    ``plan`` (no deadline): the loop's actions; its predicted return is POPLIN's best score."""
    from gne.config import bricks_of
    from gne.serve.decide import Decider, DeployConfig, system_of_env

    c, system, model, actor = bricks
    deploy = DeployConfig(system=system_of_env(c.env, c.budget.T), **bricks_of(c))
    decider = Decider(deploy, {"model": model.state_dict(), "actor": actor.state_dict()})
    obs = states(system)
    policy = actor.policy(model)
    seed_everything(5)
    expected = [policy(s) for s in obs]
    decider.begin(5)
    served = [decider.decide(s) for s in obs]
    for (a, info), out in zip(expected, served, strict=True):
        assert out["action"] == a if system.discrete else out["action"].tolist() == list(a)
        assert out["predicted_return"] == info["best_score"]


@pytest.mark.parametrize("overrides, message", [
    (("planner.iterations=0",), "planner.iterations must be >= 1, got 0"),
    (("planner.fraction=0",), "planner.fraction must be in (0, 1], got 0.0"),
    (("planner.fraction=1",), "planner.fraction=1 leaves no rollouts for the CEM iterations"),
    (("planner.samples=-1",), "planner.samples must be >= 0, got -1"),
    (("planner.elites=1.5",), "planner.elites must be a fraction in (0, 1) or a whole count >= 1"),
    (("planner.min_prob=1",), "planner.min_prob must be in [0, 1), got 1.0"),
    (("planner.min_std=-0.1",), "planner.min_std must be >= 0, got -0.1"),
    (("planner.temperature=0",), "planner.temperature must be > 0"),
])
def test_bad_knobs_are_refused_by_key(overrides, message):
    with pytest.raises(ConfigError) as err:
        compose("planner=poplin", *overrides)
    assert message in str(err.value)


def test_a_budget_the_knobs_cannot_split_is_refused_before_any_work():
    c = compose("planner=poplin", "budget.n=3", "planner.iterations=2")
    with pytest.raises(ConfigError, match=r"planner\.fraction=0\.5 of n=3 leaves 1 rollouts for "
                                          r"planner\.iterations=2"):
        agent_name(c)  # the run's name is made before anything is written
    space = gym.spaces.Discrete(3)
    with pytest.raises(ConfigError, match=r"planner\.min_prob=0\.4 x 3 actions must be < 1"):
        POPLINPlanner(POPLINConfig(min_prob=0.4), 10, 2, Fixed(torch.tensor(0)), space)
    with pytest.raises(ConfigError, match="bounded action space"):
        POPLINPlanner(POPLINConfig(), 10, 2, Fixed(torch.zeros(1)), gym.spaces.Box(-float("inf"), 0.0, (1,)))
