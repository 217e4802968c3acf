"""Contract tests, parametrized over every registered brick implementation (as SB3
parametrizes its save/load tests over all algorithms): a new brick inherits them by
registering, and declares next to its code (gne/bricks.py: ``Brick``) what they need:
``SMOKE`` (the overrides of a quick run), ``ACTIONS`` (the action types it serves) and
``CASES`` (its further cases, e.g. ``model.sampling=stochastic``), with no edit here.

Each brick runs on one system of each action type it serves (Acrobot: discrete, Cartpole:
continuous), as it is and in each declared case; each unique smoke config (by its config
hash): records N+1 `mean_reward` points and a FINISHED run under a paper-style agent name; a
run killed in its third episode resumes (the same MLflow run) and ends with exactly the
numbers of an uninterrupted run of the same seed, which is also the determinism check. On a
system of an action type it does not serve, a brick is refused before any work.
"""
from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import pytest

from gne.bricks import ACTORS, CONTINUOUS, DISCRETE, EXPLORERS, GUIDES, MODELS, PLANNERS, RUNNERS, VALUES
from gne.config import ConfigError, compose, config_hash, register
from gne.run import run
from gne.store import Recorder, mean_rewards
from tests.helpers import store_runs

register()
REGISTRIES = {"model": MODELS, "guide": GUIDES, "explorer": EXPLORERS, "planner": PLANNERS,
              "value": VALUES, "actor": ACTORS, "runner": RUNNERS}
SMOKE = ("budget=smoke", "progress=false")
SYSTEMS = {DISCRETE: "acrobot", CONTINUOUS: "cartpole"}  # one system of each action type

_composed = lru_cache(maxsize=None)(compose)  # collection composes each config once


def _overrides(group: str, name: str, impl: type, env: str) -> tuple[str, ...]:
    ov = (*SMOKE, f"env={env}", f"{group}={name}", *impl.SMOKE)
    cfg = _composed(*ov)
    # the system's model and guide, which most bricks run with, get their quick knobs too
    quick = (*(o for o in MODELS.get(cfg.model).SMOKE if o.startswith("model.")),
             *(o for o in GUIDES.get(cfg.guide).SMOKE if o.startswith("guide.")))
    return ov + tuple(o for o in quick if o.split("=")[0] not in {x.split("=")[0] for x in ov})


CONF = Path(__file__).resolve().parents[1] / "conf"


def options_of(group: str, schema_name: str) -> list[str]:
    """The conf/<group>/*.yaml options composed on schema ``base_<schema_name>``."""
    return sorted(y.stem for y in (CONF / group).glob("*.yaml")
                  if re.search(rf"\bbase_{schema_name}\b", y.read_text()))


def _option(group: str, schema_name: str, env: str = "acrobot") -> str:
    """The option a schema is tested by: its namesake, else the system's own (model=cartpole
    on Cartpole), else the first."""
    opts = options_of(group, schema_name)
    return next((o for o in (schema_name, env) if o in opts), opts[0])


def _bricks():
    """(group, option, implementation) of every registered schema."""
    for group, registry in REGISTRIES.items():
        for schema_name, impl in registry.options():
            yield group, schema_name, impl


def _cases() -> list:
    seen, cases = set(), []
    for group, schema_name, impl in _bricks():
        for action in impl.ACTIONS:
            env = SYSTEMS[action]
            name = _option(group, schema_name, env)
            for case in ((), *impl.CASES):
                ov = (*_overrides(group, name, impl, env), *case)
                h = config_hash(_composed(*ov))
                if h in seen:  # e.g. value=total is the RS default: run each config once
                    continue
                seen.add(h)
                cases.append(pytest.param(ov, id="-".join((f"{group}={name}", action, *case))))
    return cases


@pytest.mark.parametrize("overrides", _cases())
def test_brick_contract(overrides, make_cfg, new_store, monkeypatch):
    ref_uri, uri = new_store("ref.db"), new_store("k.db")
    run(make_cfg(*overrides, f"tracking.uri={ref_uri}"))
    client, (ref,) = store_runs(ref_uri)
    reference = mean_rewards(client, ref.info.run_id)
    assert ref.info.status == "FINISHED" and len(reference) == 3 + 1
    # the name the bricks give themselves (each names its part), whatever the brick
    cfg = compose(*overrides)
    assert ref.data.tags["gne.agent"] == RUNNERS.get(cfg.runner).agent_name(cfg)

    real_episode, calls = Recorder.episode, {"n": 0}

    def killed_in_third_episode(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt("operator stopped the live test")
        return real_episode(self, *args, **kwargs)

    monkeypatch.setattr(Recorder, "episode", killed_in_third_episode)
    with pytest.raises(KeyboardInterrupt):
        run(make_cfg(*overrides, f"tracking.uri={uri}"))
    client, (killed,) = store_runs(uri)
    assert killed.info.status == "KILLED"
    monkeypatch.setattr(Recorder, "episode", real_episode)

    run(make_cfg(*overrides, f"tracking.uri={uri}"))
    client, runs = store_runs(uri)
    done = [r for r in runs if r.info.status == "FINISHED"]
    assert len(done) == 1
    assert done[0].info.run_id == killed.info.run_id  # resumed, not restarted
    assert mean_rewards(client, done[0].info.run_id) == pytest.approx(reference, abs=1e-7)


def _misfits() -> list:
    return [pytest.param(group, name, impl, action, id=f"{group}={name}-{action}")
            for group, name, impl in _bricks() for action in SYSTEMS if action not in impl.ACTIONS]


@pytest.mark.parametrize("group, schema_name, impl, action", _misfits())
def test_a_brick_refuses_an_action_type_it_does_not_serve(group, schema_name, impl, action, make_cfg, store):
    env = SYSTEMS[action]
    ov = _overrides(group, _option(group, schema_name, env), impl, env)
    with pytest.raises(ConfigError):
        run(make_cfg(*ov, f"tracking.uri={store}"))
    assert store_runs(store)[1] == []  # refused before any work: nothing was recorded


def test_every_brick_has_a_yaml_and_every_yaml_a_brick():
    for group, registry in REGISTRIES.items():
        names = {n for n, _ in registry.options()}
        for yaml in (CONF / group).glob("*.yaml"):
            bases = set(re.findall(r"base_(\w+)", yaml.read_text()))
            assert bases <= names, f"{yaml} names an unregistered schema"
        for name in names:
            assert options_of(group, name), f"no conf/{group}/*.yaml is composed on base_{name}"


@pytest.mark.parametrize("overrides,name", [
    ((), "RSActor(n=100,L=10)"),
    (("explorer=none",), "MBPO(DQN)"),
    (("explorer=heating", "value=bootstrap"), "DQN(n=100,L=10)-Guide&Explore"),
    (("explorer=epsgreedy",), "DQN(n=100,L=10)-EpsGreedyExplore"),
    (("explorer=epsgreedy", "explorer.epsilon=0.4"), "DQN(n=100,L=10)-EpsGreedyExplore(ε=0.4)"),
    (("runner=model_free", "guide=dqn_paper"), "DQN"),
    (("env=cartpole",), "RSActor(n=500,L=20)"),
    (("env=cartpole", "explorer=heating", "value=bootstrap"), "SAC(n=500,L=20)-Guide&Explore"),
    (("env=cartpole", "explorer=none"), "MBPO(SAC)"),
    (("env=cartpole", "runner=model_free", "guide=sac_paper"), "SAC"),
    (("env=cartpole", "model=oracle", "planner=cem"), "CEMActor(n=500,L=20,i=5)"),
    (("explorer=heating", "value=bootstrap", "planner=poplin"), "DQN(n=100,L=10)-Guide&Explore+POPLIN(i=2)"),
])
def test_agent_names_are_the_papers(overrides, name):
    cfg = compose(*overrides)
    assert RUNNERS.get(cfg.runner).agent_name(cfg) == name


@pytest.mark.parametrize("name, impl", [pytest.param(n, i, id=f"guide={n}") for n, i in GUIDES.options()])
def test_guide_names_the_sb3_class_it_builds(name, impl):
    # the model-free runner resumes with Guide.SB3.load: it must be the class sb3() builds
    from gne.systems import make_system
    env = SYSTEMS[impl.ACTIONS[0]]
    cfg = compose(*_overrides("guide", _option("guide", name, env), impl, env))
    if impl.model_free(cfg.guide) is not None:
        pytest.skip(f"guide={name} is no model-free runner's")
    system = make_system(cfg.env, cfg.budget.T)
    assert type(impl.sb3(cfg.guide, system.env, seed=0)) is impl.SB3
