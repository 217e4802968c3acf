"""The served actor (gne.serve) plans as the loop's PlanningActor for every planner and value
knob: MPPI aggregation, keep_best, κ·disagreement on an ensemble, with and without a
deadline, request by request within an episode and afresh at the next."""
from __future__ import annotations

import copy

import numpy as np
import pandas as pd
import pytest

from tests.test_campaign import KNOBS, SMALL

NAMES = [f"obs_{i}" for i in range(6)]


@pytest.fixture(scope="module")
def knob_run(tmp_path_factory):
    """One ITERATEDMBRL episode with every knob on, its actor logged and loaded back."""
    import mlflow

    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.config import compose
    from gne.loop import iterated_mbrl
    from gne.serve.actor_model import log_run_actor
    from gne.systems import make_system

    tmp = tmp_path_factory.mktemp("knobs")
    c = compose("env=acrobot", "budget=smoke", *SMALL[2:-2], *KNOBS)
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    traces = iterated_mbrl(system, model, actor, 1, c.budget.T, c.seed)
    mlflow.set_tracking_uri(f"sqlite:///{tmp / 'mlflow.db'}")
    exp = mlflow.create_experiment("knobs", artifact_location=(tmp / "artifacts").as_uri())
    with mlflow.start_run(experiment_id=exp):
        uri = log_run_actor(c, model, actor)
    return c, system, model, actor, traces[-1].obs[:10], mlflow.pyfunc.load_model(uri)


def loop_actions(actor, model, states, seed: int, policy=None) -> list[int]:
    """The in-loop policy's actions on ``states`` as one episode seeded with ``seed``
    (``policy``: an earlier episode's, continued; None: a fresh one, as the loop makes)."""
    from gne.seeds import seed_everything

    policy = policy or actor.policy(model)
    seed_everything(seed)
    return [int(policy(s)[0]) for s in states]


def one_by_one(served, states, seed: int, **params) -> pd.DataFrame:
    """One request per step, ``seed`` on the episode's first (as the plant asks)."""
    rows = [served.predict(pd.DataFrame(s.reshape(1, -1).astype(np.float64), columns=NAMES),
                           params={**params, **({"seed": seed} if t == 0 else {})})
            for t, s in enumerate(states)]
    return pd.concat(rows, ignore_index=True)


def test_each_knob_changes_these_actions(knob_run):
    """The knobs are on where it shows: turning any one off changes the loop's actions, so
    the served actor's matching them (below) is not the default planner's doing."""
    from gne.actors import make_actor

    c, system, model, actor, states, _ = knob_run
    on = loop_actions(actor, model, states, 5)
    for key, default in [("planner.aggregate", "best"), ("planner.keep_best", False), ("value.kappa", 0.0)]:
        off = copy.deepcopy(c)
        group, name = key.split(".")
        setattr(getattr(off, group), name, default)
        assert loop_actions(make_actor(off, system), model, states, 5) != on, key


def test_served_requests_plan_as_the_loop_within_and_across_episodes(knob_run):
    """keep_best's last sequence lives in the episode's planner: one request per step
    continues it, as the loop's policy continues from step to step; ``seed`` starts a new
    episode (a fresh planner, as the loop makes one per episode)."""
    _, _, model, actor, states, served = knob_run
    policy = actor.policy(model)
    first = loop_actions(actor, model, states, 5, policy)
    out = one_by_one(served, states, 5)
    assert out["action"].tolist() == first
    again = one_by_one(served, states, 5)  # the next episode, from the same states and seed
    assert again["action"].tolist() == first == loop_actions(actor, model, states, 5)
    # what a server that kept the last episode's plan would answer: not the loop's
    assert loop_actions(actor, model, states, 5, policy) != first
    assert np.isfinite(out["predicted_return"]).all() and (out["planned_steps"] == 4).all()


def test_a_deadline_that_does_not_pass_plans_as_the_loop(knob_run):
    """The deadline path (RandomShooting.shoot) is RandomShooting.plan with every knob; a deadline
    that passes plans a step and still answers."""
    _, _, model, actor, states, served = knob_run
    expected = loop_actions(actor, model, states, 7)
    frame = pd.DataFrame(states.astype(np.float64), columns=NAMES)
    out = served.predict(frame, params={"seed": 7, "deadline_ms": 1e7})
    assert out["action"].tolist() == expected and not out["deadline_hit"].any()
    assert one_by_one(served, states, 7, deadline_ms=1e7)["action"].tolist() == expected
    cut = served.predict(frame, params={"seed": 7, "deadline_ms": 1e-6})
    assert cut["deadline_hit"].all() and (cut["planned_steps"] == 1).all()
    assert cut["action"].isin([0, 1, 2]).all() and np.isfinite(cut["predicted_return"]).all()


def test_fit_takes_an_ensemble_with_its_members_model_named(tmp_path):
    """gne.fit has no env group for the ensemble's members to follow: without
    ``model@model.member=`` it says so in one line; with it, it fits an ensemble of that
    model and its served actor takes the fitted policy's actions."""
    import subprocess
    import sys
    from dataclasses import asdict

    import mlflow

    from gne.errors import ConfigError
    from gne.fit import compose
    from gne.fitting import fit
    from gne.models.ensemble import EnsembleModel
    from gne.seeds import seed_everything
    from tests.test_campaign import OBS, ROOT, write_random_logs

    with pytest.raises(ConfigError,
                       match=r"add model@model\.member=<acrobot\|acrobot_fast\|cartpole\|cartpole_fast\|"
                             r"darmdn\|dmc\|dmdn\|gym>"):
        compose("logs=x", "model=ensemble")
    cli = subprocess.run([sys.executable, "-m", "gne.fit", "logs=x", "model=ensemble"], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert cli.returncode == 2 and cli.stderr.count("\n") == 1 and "model@model.member=acrobot" in cli.stderr
    write_random_logs(tmp_path, 3, 40)
    c = compose(f"logs={tmp_path}/*.parquet", f"tracking.uri=sqlite:///{tmp_path / 'mlflow.db'}", "model=ensemble",
                "model@model.member=acrobot", "model.members=2", "model.member.patience=5",
                "model.member.lr_drops=0", *SMALL[:6])
    assert asdict(c.model.member) == asdict(compose("logs=x", "model=acrobot", "model.patience=5",
                                                    "model.lr_drops=0").model)
    res = fit(c)
    assert isinstance(res.model, EnsembleModel) and len(res.model.members) == 2
    states = res.logs.traces[2].obs[:5]
    seed_everything(3)
    expected = [res.policy(s)[0] for s in states]
    mlflow.set_tracking_uri(c.tracking.uri)
    out = mlflow.pyfunc.load_model(res.actor_uri).predict(pd.DataFrame(states.astype(np.float64), columns=OBS),
                                                          params={"seed": 3})
    assert out["torque"].tolist() == expected
