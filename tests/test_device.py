"""Tensors follow the device: the planners, explorers, mixture sampling and the logged reward
create what they use where their inputs are, and model=oracle refuses a GPU where its
dynamics run on the CPU only.

A machine without a GPU checks the CPU half with torch's default device set to ``meta``
(shapes, no data) while every input is on the CPU: a tensor created without ``device=``
lands on meta, and mixing it with the CPU inputs raises or shows in the devices recorded.
The CUDA half runs where ``torch.cuda.is_available()``.
"""
from __future__ import annotations

import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "disable")

from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch

from gne.config import ConfigError
from gne.explorers.epsgreedy import EpsGreedyConfig, EpsGreedyExplorer
from gne.explorers.random import Pi0
from gne.models.mixture import _sample_mixture
from gne.models.oracle import OracleConfig, OracleModel, check_device, runs_anywhere
from gne.planning import trajopt
from gne.planning.cem import CEMConfig, CEMPlanner
from gne.planning.values import ScoreFunction
from gne.systems import acrobot, cartpole
from gne.systems.reward import QuadraticReward

CPU = torch.device("cpu")
BOX = gym.spaces.Box(np.array([-1.0, 0.0], np.float32), np.array([1.0, 2.0], np.float32))
needs_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")


class Recorder:
    """A toy problem (a point moved by its action, reward −|next|²) that keeps the device
    of every tensor the planner hands it."""

    def __init__(self) -> None:
        self.devices: set[torch.device] = set()

    def step(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        self.devices |= {obs.device, act.device}
        a = act.reshape(obs.shape[0], -1).to(obs.dtype)
        return obs + 0.1 * a.sum(-1, keepdim=True)

    def reward(self, obs: torch.Tensor, act: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
        self.devices |= {obs.device, act.device, nxt.device}
        return -(nxt * nxt).sum(-1)

    def score(self, rewards: torch.Tensor, last_obs: torch.Tensor) -> torch.Tensor:
        self.devices |= {rewards.device, last_obs.device}
        return rewards.sum(-1)


def _cem_decisions(space: gym.Space, cfg: CEMConfig, device=None, decisions: int = 2):
    """Two seeded CEM decisions from s = [0.5] (the second warm-started, keep_best on when
    asked): the actions, the planner and what its toy problem saw."""
    torch.manual_seed(0)
    kw = {} if device is None else {"device": device}
    cem, toy = CEMPlanner(cfg, 64, 6, None, space, **kw), Recorder()
    s = torch.tensor([0.5], device=CPU)  # explicit: the caller's state, not the default device
    actions = [cem.plan(s, toy.step, toy.reward, ScoreFunction(toy.score)).action for _ in range(decisions)]
    return actions, cem, toy


def _planner_tensors(cem: CEMPlanner) -> list[torch.Tensor]:
    kept = [t for t in (cem._mean, cem._best) if t is not None]
    return kept + ([] if cem.discrete else [cem.lo, cem.hi, cem.mid, cem.half])


@pytest.mark.parametrize("space", [BOX, gym.spaces.Discrete(3)], ids=["box", "discrete"])
@pytest.mark.parametrize("ideas", [{}, {"keep_best": True, "aggregate": "mppi"}], ids=["plain", "ideas"])
def test_cem_creates_every_tensor_on_its_device(space, ideas):
    """device=torch.device('cpu') given explicitly, the default device meta: every tensor
    the rollouts, the score and the planner hold is on the CPU, and the actions are bit for
    bit those of a CEM built without ``device`` under the ordinary default."""
    cfg = CEMConfig(iterations=3, elites=8, **ideas)
    with torch.device("meta"):
        actions, cem, toy = _cem_decisions(space, cfg, device=CPU)
    assert toy.devices == {CPU}
    assert {t.device for t in _planner_tensors(cem)} == {CPU} and len(_planner_tensors(cem)) >= 2
    assert all(a.device == CPU for a in actions)
    reference, _, _ = _cem_decisions(space, cfg)
    assert all(torch.equal(a, b) for a, b in zip(actions, reference, strict=True))


def test_cem_moves_what_it_keeps():
    """``to`` (what ``plan`` calls with the state's device) moves the bounds and the kept
    mean and best sequence; meta stands for CUDA here."""
    _, cem, _ = _cem_decisions(BOX, CEMConfig(iterations=2, elites=8, keep_best=True), decisions=1)
    assert cem._mean is not None and cem._best is not None
    assert cem.to("meta") is cem and cem.device == torch.device("meta")
    assert {t.device.type for t in _planner_tensors(cem)} == {"meta"} and len(_planner_tensors(cem)) == 6


@needs_cuda
@pytest.mark.parametrize("space", [BOX, gym.spaces.Discrete(3)], ids=["box", "discrete"])
def test_cem_decides_on_cuda(space):
    cuda = torch.device("cuda")
    cem, toy = CEMPlanner(CEMConfig(iterations=3, elites=8), 64, 6, None, space, device=cuda), Recorder()
    for _ in range(2):  # the second decision warm-starts from the first's mean
        plan = cem.plan(torch.tensor([0.5], device=cuda), toy.step, toy.reward, ScoreFunction(toy.score))
    assert plan.action.device.type == "cuda" and {d.type for d in toy.devices} == {"cuda"}
    assert all(t.device.type == "cuda" for t in _planner_tensors(cem))


# -- the other bricks of the rollouts ----------------------------------------------------


class GreedyGuide:
    """act(obs): the lower bound of the box, on obs's device."""

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 2, device=obs.device)


@pytest.mark.parametrize("which", ["pi0-box", "pi0-discrete", "epsgreedy"])
def test_shooting_policies_create_on_the_rollouts_device(which):
    """TRAJOPT with π0 or ε-greedy under a meta default device: CPU all through."""
    if which == "epsgreedy":
        policies = EpsGreedyExplorer(EpsGreedyConfig(), BOX, 32, GreedyGuide())
    else:
        policies = Pi0(BOX if which == "pi0-box" else gym.spaces.Discrete(3))
    toy = Recorder()
    with torch.device("meta"):
        shot = trajopt(torch.tensor([0.5], device=CPU), toy.step, toy.reward, policies, 32, 5, ScoreFunction(toy.score))
    assert toy.devices == {CPU} and shot.action.device == CPU and shot.values.device == CPU


def test_mixture_draw_indexes_on_its_device():
    """A K > 1 draw (DMDN's sample) indexes its rows on the mixture's device."""
    torch.manual_seed(0)
    logits, mu, log_sigma = torch.randn(7, 3), torch.randn(7, 3, 2), torch.randn(7, 3, 2)
    torch.manual_seed(1)
    reference = _sample_mixture(logits, mu, log_sigma, det=False)
    torch.manual_seed(1)
    with torch.device("meta"):
        out = _sample_mixture(logits, mu, log_sigma, det=False)
    assert out.device == CPU and torch.equal(out, reference)


def test_logged_reward_follows_the_rollouts_device():
    """reward=logged (QuadraticReward) fitted on the CPU, called with CPU rollouts under a
    meta default device; its checkpoint is on the CPU whatever device it ran on."""
    rng = np.random.default_rng(0)
    obs, act, nxt = rng.normal(size=(50, 2)), rng.integers(0, 3, 50), rng.normal(size=(50, 2))
    fitted = QuadraticReward(3)
    fitted.fit(obs, act, nxt, -(nxt ** 2).sum(-1))
    args = (torch.as_tensor(obs), torch.as_tensor(act), torch.as_tensor(nxt))
    reference = fitted(*args)
    with torch.device("meta"):
        out = fitted(*args)
    assert out.device == CPU and torch.equal(out, reference)
    assert {t.device for t in fitted.state_dict().values()} == {CPU}
    moved = fitted(*(a.to("meta") for a in args))  # rollouts elsewhere (meta for CUDA): the fit follows
    assert moved.device.type == "meta" and fitted.coef.device.type == "meta"


# -- model=oracle: the dynamics decide -------------------------------------------------------


def test_oracle_dynamics_that_run_anywhere():
    """Acrobot's equations are plain torch; Cartpole's MuJoCo step goes through numpy."""
    assert runs_anywhere(acrobot.dynamics, torch.zeros(2, 6), torch.zeros(2, dtype=torch.long))
    assert not runs_anywhere(cartpole.dynamics, torch.zeros(2, 5), torch.zeros(2, 1))


def test_oracle_refuses_cuda_for_cpu_only_dynamics():
    """The decision, with a CUDA device object (no GPU needed to build one)."""
    path = "gne.systems.cartpole:dynamics"
    with pytest.raises(ConfigError, match=r"^device=cuda with model=oracle: env.dynamics=.*set device=cpu"):
        check_device(torch.device("cuda"), False, path)
    check_device(torch.device("cuda"), True, path)  # Acrobot's: the oracle follows the device
    check_device(CPU, False, path)  # the CPU takes any dynamics


def _system(name: str, module) -> SimpleNamespace:
    env = gym.make(cartpole.ENV_ID) if name == cartpole.ENV_ID else gym.make("Acrobot-v1")
    return SimpleNamespace(name=name, dynamics=module.dynamics, env=env)


def test_oracle_model_build_decides_off_the_cpu():
    """The whole build path on a device other than the CPU (meta stands for CUDA here):
    Acrobot's oracle is built there, Cartpole's is refused in one line naming the key."""
    acro = OracleModel(OracleConfig(), _system("acrobot", acrobot), device="meta")
    assert acro.step(torch.zeros(3, 6, device="meta"), torch.zeros(3, device="meta")).device.type == "meta"
    with pytest.raises(ConfigError, match="device=meta with model=oracle.*runs on the CPU only"):
        OracleModel(OracleConfig(), _system(cartpole.ENV_ID, cartpole), device="meta")


# -- bench/gpu.sh: which columns it measures -------------------------------------------------


def test_gpu_bench_plans_the_columns_this_machine_has():
    """``bench/gpu.sh --plan`` (measures nothing): the CPU and, where there is one, the CUDA
    column at the full counts; without CUDA it says so."""
    root = Path(__file__).resolve().parents[1]  # ≈ 7 CPU-s (imports); the timeout is for a loaded machine
    out = subprocess.run(["bash", str(root / "bench" / "gpu.sh"), "--plan"], cwd=root, capture_output=True,
                         text=True, timeout=600, env={"PATH": "/usr/bin:/bin", "PY": sys.executable})
    assert out.returncode == 0, out.stderr
    cuda = torch.cuda.is_available()
    assert ("no CUDA device" in out.stdout) is not cuda
    assert f"columns: {'cpu, cuda' if cuda else 'cpu'}; counts: n=100000, L=20" in out.stdout
