"""``planner.compile=true`` (gne/planning/compiled.py): the rollout as one compiled graph.

On deterministic bricks the compiled planner is eager random shooting (to float rounding);
on Acrobot's Guide&Explore bricks it is reproducible from the seed, a new episode's planner
reuses the compiled code, and the knob is in the config hash only when on."""
from __future__ import annotations

import gymnasium as gym
import pytest
import torch
from torch._dynamo.utils import counters

from gne.bricks import EXPLORERS, PLANNERS, VALUES
from gne.config import ConfigError, compose, config_hash
from gne.planning.shooting import RandomShooting, RSConfig, trajopt
from gne.systems import make_system
from tests.test_core_model import TOTAL
from tests.test_planning_ideas import Fixed


def smooth_policies(obs):
    """Row i plays (i + ⌊10·tanh(s)⌋) % 3: state-dependent and deterministic."""
    return (torch.arange(obs.shape[0]) + torch.floor(10 * torch.tanh(obs[:, 0])).long()) % 3


def smooth_step(obs, act):
    return torch.sin(obs) + 0.3 * (act.reshape(-1, 1).float() - 1.0)


def smooth_reward(obs, act, nxt):
    return -(nxt[:, 0] - 0.7) ** 2


def test_compiled_is_eager_shooting_on_deterministic_bricks():
    space = gym.spaces.Discrete(3)
    planner = RandomShooting(RSConfig(compile=True), 9, 5, Fixed(smooth_policies), space)
    for s in (torch.tensor([0.1]), torch.tensor([-0.4]), torch.tensor([1.3])):
        plan = planner.plan(s, smooth_step, smooth_reward, TOTAL)
        shot = trajopt(s, smooth_step, smooth_reward, smooth_policies, 9, 5, TOTAL)
        assert plan.info["winner"] == shot.best and torch.equal(plan.action, shot.action)


def test_compile_is_in_the_hash_only_when_on_and_refuses_what_it_does_not_compile():
    ge = ("explorer=heating", "value=bootstrap", "planner=rs")
    base = compose(*ge)
    assert config_hash(compose(*ge, "planner.compile=false")) == config_hash(base)
    assert config_hash(compose(*ge, "planner.compile=true")) != config_hash(base)
    with pytest.raises(ConfigError, match="planner.keep_best"):
        RSConfig(compile=True, keep_best=True).check()


@pytest.mark.slow  # two compiles of the G&E graph: ~40 s each on a busy core
def test_a_compiled_guide_and_explore_decision_is_reproducible_and_compiled_once():
    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.traces import rollout

    cfg = compose("explorer=heating", "value=bootstrap", "planner.compile=true", "model=oracle",
                  "guide.steps_per_episode=300", "guide.learning_starts=100", "budget.T=50")
    system = make_system(cfg.env, cfg.budget.T)
    model = MODELS.make(cfg.model, system)
    actor = make_actor(cfg, system)
    space, n, L = system.env.action_space, cfg.budget.n, cfg.budget.L
    trace = rollout(lambda s: (space.sample(), {}), system, cfg.budget.T, seed=0)
    actor.guide.learn(model, [trace])
    score = VALUES.make(cfg.value, guide=actor.guide)
    s = torch.as_tensor(trace.obs[7], dtype=torch.float32)

    def decide(planner, seed):
        torch.manual_seed(seed)
        return planner.plan(s, model.step, system.reward, score)

    first = PLANNERS.make(cfg.planner, n, L, EXPLORERS.make(cfg.explorer, space, n, actor.guide), space)
    a, b = decide(first, 3), decide(first, 3)
    assert torch.equal(a.action, b.action) and a.info == b.info
    graphs = counters["stats"]["unique_graphs"]
    episode2 = PLANNERS.make(cfg.planner, n, L, EXPLORERS.make(cfg.explorer, space, n, actor.guide), space)
    c = decide(episode2, 3)
    assert counters["stats"]["unique_graphs"] == graphs, "a new episode's planner recompiled"
    assert torch.equal(a.action, c.action) and int(c.action) in range(space.n)
