"""Every planner honours the served actor's ``deadline_ms`` at its own checks (CEM and POPLIN
between iterations), and without a deadline that passes the served actor is the loop's."""
from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest
import torch

NAMES = [f"obs_{i}" for i in range(6)]
FAST = ("budget=smoke", "model.patience=5", "model.lr_drops=0")


@pytest.fixture(scope="module")
def served_cem(tmp_path_factory):
    """One ITERATEDMBRL episode of a CEM actor, its actor logged and loaded back by MLflow."""
    import mlflow

    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.config import compose
    from gne.loop import iterated_mbrl
    from gne.serve.actor_model import log_run_actor
    from gne.systems import make_system

    tmp = tmp_path_factory.mktemp("cem")
    c = compose("env=acrobot", *FAST, "planner=cem")
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    traces = iterated_mbrl(system, model, actor, 1, c.budget.T, c.seed)
    mlflow.set_tracking_uri(f"sqlite:///{tmp / 'mlflow.db'}")
    exp = mlflow.create_experiment("cem", artifact_location=(tmp / "artifacts").as_uri())
    with mlflow.start_run(experiment_id=exp):
        uri = log_run_actor(c, model, actor)
    return c, model, actor, traces[-1].obs[:6], mlflow.pyfunc.load_model(uri)


def test_a_served_cem_actor_honours_deadline_ms(served_cem):
    from gne.seeds import seed_everything

    c, model, actor, states, served = served_cem
    L, iterations = c.budget.L, c.planner.iterations
    policy = actor.policy(model)
    seed_everything(7)
    expected = [int(policy(s)[0]) for s in states]
    frame = pd.DataFrame(states.astype(np.float64), columns=NAMES)
    full = served.predict(frame, params={"seed": 7, "deadline_ms": 1e7})  # never passes: the loop's plan
    assert full["action"].tolist() == expected and not full["deadline_hit"].any()
    assert (full["planned_steps"] == iterations * L).all()
    cut = served.predict(frame, params={"seed": 7, "deadline_ms": 1e-6})  # passed at once: one iteration
    assert cut["deadline_hit"].all() and (cut["planned_steps"] == L).all()
    assert cut["action"].isin([0, 1, 2]).all() and np.isfinite(cut["predicted_return"]).all()
    # the first iteration's draws are the full plan's: its best is a lower bound of the full one's
    assert (cut["predicted_return"].iloc[0] <= full["predicted_return"].iloc[0])


@pytest.mark.parametrize("planner", ["cem", "poplin"])
def test_planners_stop_between_iterations(planner):
    """``plan(deadline=...)``: a deadline already passed stops after the first iteration (or
    POPLIN's proposals), one far off plans exactly as without one."""
    from gne.actors import make_actor
    from gne.bricks import MODELS
    from gne.config import compose
    from gne.systems import make_system

    c = compose("env=acrobot", *FAST, f"planner={planner}")
    system = make_system(c.env, c.budget.T)
    model, actor = MODELS.make(c.model, system), make_actor(c, system)
    s = torch.as_tensor(system.reset(0))
    plans = {}
    for name, deadline in [("none", None), ("far", time.perf_counter() + 1e4), ("passed", time.perf_counter())]:
        torch.manual_seed(3)
        policy = actor.policy(model)
        plans[name] = policy.decide(s.numpy(), deadline)
    assert plans["none"].action == plans["far"].action and not plans["far"].cut
    assert plans["none"].predicted_return == plans["far"].predicted_return
    assert plans["passed"].cut and plans["passed"].steps == c.budget.L
    assert plans["far"].steps == (c.planner.iterations + (planner == "poplin")) * c.budget.L
