"""Cartpole swing-up: dm_control suite ``cartpole``/``swingup`` as a gymnasium env.

Observation [x, ẋ, cos θ, sin θ, θ̇] (float32; θ = 0 is upright), action in [−1, 1]^1
(the motor's control, gear 10), control timestep 0.01 s. The episode length is gne's T:
dm_control's own 10 s time limit is switched off (task kwarg ``time_limit=inf``), the env never
terminates nor truncates by itself. The start state is dm_control's: cart at 0.01·N(0,1),
pole at π + 0.01·N(0,1) (hanging), velocities 0.01·N(0,1); ``reset(seed=s)`` reseeds the
task's random state so a seed fixes the start state.

``reward`` reproduces the suite's smooth swing-up reward (product of tolerances) in torch,
batched, from ``next_obs`` and ``action``: dm_control computes it on the physics state after
the step, the very state the next observation is read from, with the control just applied.

``dynamics`` is the true transition on a batch of observations, MuJoCo's own physics on
the very model dm_control loads (``mujoco.rollout``, batched in C), for planning on the
real system (model=oracle).

Importing this module registers ``CartpoleSwingup-v0``, so the config id
``gne.systems.cartpole:CartpoleSwingup-v0`` works with ``gymnasium.make`` on its own.
"""
from __future__ import annotations

import math
from typing import Optional

import gymnasium as gym
import numpy as np
import torch

from gne.systems.dmc import DMCEnv

ENV_ID = "CartpoleSwingup-v0"

# dm_control.utils.rewards.tolerance, gaussian sigmoid, its default value_at_margin.
_VALUE_AT_MARGIN = 0.1
_GAUSS_SCALE2 = -2.0 * math.log(_VALUE_AT_MARGIN)  # scale**2 with scale = sqrt(-2 ln 0.1)


def _tolerance_gaussian(x: torch.Tensor, margin: float) -> torch.Tensor:
    """``rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='gaussian')`` (value 0.1 at margin).

    In bounds means x == 0, where the gaussian is 1 too, so no branch is needed.
    """
    d = x / margin
    return torch.exp(-0.5 * _GAUSS_SCALE2 * d * d)


def _tolerance_quadratic0(x: torch.Tensor, margin: float) -> torch.Tensor:
    """``rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='quadratic', value_at_margin=0)``."""
    d = x / margin
    return torch.where(d.abs() < 1, 1 - d * d, torch.zeros_like(d))


def reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """dm_control cartpole swing-up (smooth) reward, in [0, 1], batched over leading dims.

    upright = (cos θ + 1)/2, centered = (1 + tol(x, margin 2))/2,
    small_control = (4 + tol_quadratic(u, margin 1, value 0 at margin))/5,
    small_velocity = (1 + tol(θ̇, margin 5))/2; reward = their product, with x, cos θ, θ̇
    from ``next_obs`` [..., 5] and u from ``action`` [..., 1]. ``obs`` is unused.
    """
    x, cos, thetadot = next_obs[..., 0], next_obs[..., 2], next_obs[..., 4]
    u = action[..., 0].to(next_obs.dtype)
    upright = (cos + 1) / 2
    centered = (1 + _tolerance_gaussian(x, 2.0)) / 2
    small_control = (4 + _tolerance_quadratic0(u, 1.0)) / 5
    small_velocity = (1 + _tolerance_gaussian(thetadot, 5.0)) / 2
    return upright * small_control * small_velocity * centered


class CartpoleSwingupEnv(DMCEnv):
    """dm_control ``cartpole``/``swingup`` through the suite's wrapper, the observation in the
    paper's order [x, ẋ, cos θ, sin θ, θ̇] (see the module docstring)."""

    def __init__(self, render_mode: Optional[str] = None):
        super().__init__("cartpole/swingup", render_mode)
        self._obs = np.zeros(5, dtype=np.float32)

    def obs_width(self) -> int:
        return 5

    def _convert(self, observation) -> np.ndarray:
        pos, vel = observation["position"], observation["velocity"]
        o = self._obs
        o[0], o[1], o[2], o[3], o[4] = pos[0], vel[0], pos[1], pos[2], vel[1]
        return o.copy()


class MujocoDynamics:
    """The cart-pole's true transition for a batch: dm_control's MuJoCo model stepped by
    ``mujoco.rollout`` (C threads; nothing loops over the batch in Python).

    obs [x, ẋ, cos θ, sin θ, θ̇] -> qpos [x, atan2(sin θ, cos θ)], qvel [ẋ, θ̇] (the hinge
    only sees θ through cos/sin, so dropping its multiple of 2π changes nothing); the
    control is clipped to [−1, 1] as the env clips it, held for the control timestep
    (dm_control's ``n_sub_steps`` physics steps, 1 here: 0.01 s / 0.01 s), and the
    observation is read back from the final qpos/qvel. The constraint solver (only the
    slider's limit at |x| = 1.8 needs it) starts every row from a zero warm start, so a
    row's result does not depend on its neighbours or the thread count.
    """

    def __init__(self, nthread: Optional[int] = None):
        import mujoco
        from dm_control import suite
        from mujoco import rollout

        env = suite.load("cartpole", "swingup")
        self._physics = env.physics  # owns the MjModel below
        self.model = env.physics.model.ptr
        m = self.model
        self.n_sub_steps = int(round(env.control_timestep() / m.opt.timestep))
        self.nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        # FULLPHYSICS rows are [time, qpos, qvel, act, plugin]; the cart-pole has no act/plugin
        if (m.nq, m.nv, m.nu, self.nstate) != (2, 2, 1, 1 + m.nq + m.nv):
            raise RuntimeError(f"unexpected cartpole model: nq={m.nq} nv={m.nv} nu={m.nu} "
                               f"nstate={self.nstate}")
        self.lo, self.hi = (float(v) for v in m.actuator_ctrlrange[0])
        # one MjData per pool thread; 0 threads: rollouts run on the calling thread
        self.nthread = torch.get_num_threads() if nthread is None else nthread
        self.nthread = self.nthread if self.nthread > 1 else 0
        self._pool = rollout.Rollout(nthread=self.nthread)
        self._data = [mujoco.MjData(m) for _ in range(max(1, self.nthread))]
        self._models: dict[int, list] = {}  # batch size -> [model] * B (skip_checks wants it)

    def __call__(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        x = obs.detach().to("cpu", torch.float64).numpy()
        B = x.shape[0]
        u = act.detach().to("cpu", torch.float64).reshape(B, 1).numpy()
        state0 = np.empty((B, self.nstate))
        state0[:, 0] = 0.0  # time: the cart-pole does not depend on it
        state0[:, 1] = x[:, 0]
        state0[:, 2] = np.arctan2(x[:, 3], x[:, 2])
        state0[:, 3] = x[:, 1]
        state0[:, 4] = x[:, 4]
        control = np.empty((B, self.n_sub_steps, 1))
        control[:] = np.clip(u, self.lo, self.hi)[:, None, :]
        models = self._models.get(B)
        if models is None:
            models = self._models[B] = [self.model] * B
        states = np.empty((B, self.n_sub_steps, self.nstate))
        sensordata = np.empty((B, self.n_sub_steps, self.model.nsensordata))
        self._pool.rollout(models, self._data, state0, control,
                           control_spec=_MJSTATE_CTRL, skip_checks=True, nstep=self.n_sub_steps,
                           initial_warmstart=np.zeros((B, self.model.nv)), state=states,
                           sensordata=sensordata)
        last = states[:, -1]
        theta = last[:, 2]
        out = np.stack([last[:, 1], last[:, 3], np.cos(theta), np.sin(theta), last[:, 4]], -1)
        return torch.from_numpy(out).to(obs.dtype)


_MJSTATE_CTRL = 1 << 6  # mujoco.mjtState.mjSTATE_CTRL (without importing mujoco here)
_DYNAMICS: Optional[MujocoDynamics] = None


def dynamics(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """dm_control cartpole/swingup's step on a batch: obs [B, 5], act [B, 1] (or [B]) ->
    next obs [B, 5] in obs's dtype (computed in float64, MuJoCo's). The MuJoCo model and
    its thread pool (``torch.get_num_threads()`` threads) are built on the first call."""
    global _DYNAMICS
    if _DYNAMICS is None:
        _DYNAMICS = MujocoDynamics()
    return _DYNAMICS(obs, act)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:CartpoleSwingupEnv")
