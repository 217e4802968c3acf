"""Acrobot with the paper's continuous reward (gymnasium's dynamics, no termination).

Observation (gymnasium): [cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2]; actions {0, 1, 2} are the
torques {−1, 0, 1}; start state uniform in [−0.1, 0.1]^4 (gymnasium's reset).

``dynamics`` is gymnasium's own transition in batched torch, for planning on the real system
(model=oracle).
"""
from __future__ import annotations

import math

import torch


def reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """Height of the tip over the hanging position, r = 2 − cos θ1 − cos(θ1 + θ2) ∈ [0, 4].

    Computed on ``next_obs`` (the state the action led to), batched over leading dims,
    with cos(θ1 + θ2) = cos θ1 cos θ2 − sin θ1 sin θ2.
    """
    c1, s1, c2, s2 = next_obs[..., 0], next_obs[..., 1], next_obs[..., 2], next_obs[..., 3]
    return 2.0 - c1 - (c1 * c2 - s1 * s2)


# -- the true dynamics, batched (planning on the real system, model=oracle) ----------------
# gymnasium AcrobotEnv's constants and equations (book_or_nips="book", no torque noise).
DT = 0.2
_M1 = _M2 = 1.0  # link masses
_L1 = 1.0  # length of link 1
_LC1 = _LC2 = 0.5  # centres of mass
_I1 = _I2 = 1.0  # moments of inertia
_G = 9.8
MAX_VEL_1, MAX_VEL_2 = 4 * math.pi, 9 * math.pi


_State = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


def _dsdt(theta1: torch.Tensor, theta2: torch.Tensor, dtheta1: torch.Tensor,
          dtheta2: torch.Tensor, torque: torch.Tensor) -> _State:
    """gymnasium's ``AcrobotEnv._dsdt`` ("book" equations), elementwise over a batch."""
    cos2, sin2 = torch.cos(theta2), torch.sin(theta2)
    d1 = _M1 * _LC1**2 + _M2 * (_L1**2 + _LC2**2 + 2 * _L1 * _LC2 * cos2) + _I1 + _I2
    d2 = _M2 * (_LC2**2 + _L1 * _LC2 * cos2) + _I2
    phi2 = _M2 * _LC2 * _G * torch.cos(theta1 + theta2 - math.pi / 2.0)
    phi1 = (-_M2 * _L1 * _LC2 * dtheta2**2 * sin2
            - 2 * _M2 * _L1 * _LC2 * dtheta2 * dtheta1 * sin2
            + (_M1 * _LC1 + _M2 * _L1) * _G * torch.cos(theta1 - math.pi / 2)
            + phi2)
    ddtheta2 = ((torque + d2 / d1 * phi1 - _M2 * _L1 * _LC2 * dtheta1**2 * sin2 - phi2)
                / (_M2 * _LC2**2 + _I2 - d2**2 / d1))
    ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
    return dtheta1, dtheta2, ddtheta1, ddtheta2


def _euler(y: _State, k: _State, h: float) -> _State:
    """y + h k, component by component (one RK4 stage's argument)."""
    a, b, c, d = (yi + h * ki for yi, ki in zip(y, k, strict=True))
    return a, b, c, d


def _wrap(x: torch.Tensor) -> torch.Tensor:
    """gymnasium's ``wrap(x, -π, π)`` (its while loops as one remainder)."""
    return torch.remainder(x + math.pi, 2 * math.pi) - math.pi


def dynamics(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """gymnasium ``AcrobotEnv.step`` on a batch of observations: obs [B, 6], act [B] (or
    [B, 1]) in {0, 1, 2} -> next obs [B, 6], in obs's dtype.

    The angles are recovered as atan2(sin, cos) (the observation holds no more); one RK4
    step of dt = 0.2 as gymnasium's ``rk4`` takes it (the torque held constant), then the
    angles are wrapped to [−π, π] and the velocities clipped to ±4π, ±9π. Computed in
    float64, as gymnasium does, so a float32 observation loses nothing here.
    """
    x = obs.to(torch.float64)
    theta1 = torch.atan2(x[:, 1], x[:, 0])
    theta2 = torch.atan2(x[:, 3], x[:, 2])
    y: _State = (theta1, theta2, x[:, 4], x[:, 5])
    torque = act.reshape(-1).to(torch.float64) - 1.0  # actions {0, 1, 2} -> torques {−1, 0, 1}
    h = DT / 2.0
    k1 = _dsdt(*y, torque)
    k2 = _dsdt(*_euler(y, k1, h), torque)
    k3 = _dsdt(*_euler(y, k2, h), torque)
    k4 = _dsdt(*_euler(y, k3, DT), torque)
    th1, th2, dth1, dth2 = (yi + DT / 6.0 * (a + 2 * b + 2 * c + d)
                            for yi, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True))
    # wrapping changes no cos/sin but keeps the float64 angles gymnasium would hold
    th1, th2 = _wrap(th1), _wrap(th2)
    dth1 = dth1.clamp(-MAX_VEL_1, MAX_VEL_1)
    dth2 = dth2.clamp(-MAX_VEL_2, MAX_VEL_2)
    out = torch.stack([torch.cos(th1), torch.sin(th1), torch.cos(th2), torch.sin(th2), dth1, dth2], -1)
    return out.to(obs.dtype)
