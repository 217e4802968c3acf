"""Contract tests, parametrized over every registered brick implementation (as SB3
parametrizes its save/load tests over all algorithms): a new brick inherits them by
registering (with ``SMOKE`` overrides if it needs any).

Each unique smoke config: records N+1 `mean_reward` points and a FINISHED run under a
paper-style agent name; a run killed in its third episode resumes (the same MLflow run) and ends with exactly the
numbers of an uninterrupted run of the same seed, which is also the determinism check.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from gne.bricks import ACTORS, EXPLORERS, GUIDES, MODELS, PLANNERS, RUNNERS, VALUES
from gne.config import compose, config_hash, register
from gne.run import run
from gne.store import Recorder, mean_rewards
from tests.helpers import store_runs

register()
REGISTRIES = {"model": MODELS, "guide": GUIDES, "explorer": EXPLORERS, "planner": PLANNERS,
              "value": VALUES, "actor": ACTORS, "runner": RUNNERS}
SMOKE = ("budget=smoke", "progress=false")



def _overrides(group: str, name: str, impl: type) -> tuple[str, ...]:
    ov = (*SMOKE, f"{group}={name}", *impl.SMOKE)
    cfg = compose(*ov)
    # a brick that needs the system's guide gets that guide's quick knobs too
    guide_knobs = tuple(o for o in GUIDES.get(cfg.guide).SMOKE if o.startswith("guide."))
    return ov + tuple(o for o in guide_knobs if o.split("=")[0] not in {x.split("=")[0] for x in ov})


CONF = Path(__file__).resolve().parents[1] / "conf"


def options_of(group: str, schema_name: str) -> list[str]:
    """The conf/<group>/*.yaml options composed on schema ``base_<schema_name>``."""
    return sorted(y.stem for y in (CONF / group).glob("*.yaml")
                  if re.search(rf"\bbase_{schema_name}\b", y.read_text()))


def _option(group: str, schema_name: str) -> str:
    opts = options_of(group, schema_name)
    return schema_name if schema_name in opts else opts[0]


def _cases() -> list:
    seen, cases = {}, []
    for group, registry in REGISTRIES.items():
        for schema_name, impl in registry.options():
            name = _option(group, schema_name)
            ov = _overrides(group, name, impl)
            h = config_hash(compose(*ov))
            if h in seen:  # e.g. value=total is the RS default: run each config once
                continue
            seen[h] = True
            cases.append(pytest.param(ov, id=f"{group}={name}"))
    # the model-free runner on a continuous system too: SAC's checkpoint and resume
    cases.append(pytest.param((*SMOKE, "env=cartpole", "runner=model_free", "guide=sac_paper",
                               "guide.learning_starts=50"), id="runner=model_free-sac"))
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
    cfg = compose(*_overrides("guide", _option("guide", name), impl))
    if impl.model_free(cfg.guide) is not None:
        pytest.skip(f"guide={name} is no model-free runner's")
    system = make_system(cfg.env, cfg.budget.T)
    assert type(impl.sb3(cfg.guide, system.env, seed=0)) is impl.SB3
