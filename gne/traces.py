"""Traces 𝒯: what a live test (or a random episode) recorded, and ROLLOUT on the real system."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Optional, Protocol

import numpy as np

# what a live test reads of its policy and its system (gne.bricks.Policy, gne.systems.System),
# written here so the brick protocols can name Trace without an import circle
Policy = Callable[[np.ndarray], "tuple[Any, dict[str, float]]"]


class System(Protocol):
    name: str
    ignore_termination: bool

    def reset(self, seed: int) -> np.ndarray: ...

    def step(self, action: Any) -> tuple[np.ndarray, float, bool]: ...

    def trace_rewards(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray,
                      logged: np.ndarray) -> np.ndarray: ...


@dataclass
class Trace:
    """One episode: ``obs`` [T+1, d_s] (s_1..s_{T+1}), ``actions`` [T, ...], ``rewards`` [T].

    ``info`` holds per-step extras of the actor (e.g. which rollout won each decision).
    """

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    info: dict[str, np.ndarray] = field(default_factory=dict)
    decision_time: float = 0.0  # seconds spent in the policy over the episode

    def __post_init__(self) -> None:
        T = len(self.actions)
        if self.obs.shape[0] != T + 1 or self.rewards.shape != (T,):
            raise ValueError(
                f"inconsistent trace: obs {self.obs.shape}, actions {self.actions.shape}, "
                f"rewards {self.rewards.shape}"
            )
        if not np.all(np.isfinite(self.obs)) or not np.all(np.isfinite(self.rewards)):
            raise ValueError("trace holds non-finite observations or rewards")

    @property
    def T(self) -> int:
        return len(self.actions)

    @property
    def mean_reward(self) -> float:
        """R(𝒯) = (1/T) Σ_t r_t."""
        return float(self.rewards.mean())

    def save(self, path: Path) -> None:
        extras: dict[str, Any] = {f"info_{k}": v for k, v in self.info.items()}  # numpy stubs: **kwargs vs allow_pickle
        np.savez_compressed(path, obs=self.obs, actions=self.actions, rewards=self.rewards,
                            decision_time=np.float64(self.decision_time), **extras)

    @classmethod
    def load(cls, path: Path) -> "Trace":
        try:
            with np.load(path) as data:
                info = {k[5:]: data[k] for k in data.files if k.startswith("info_")}
                return cls(obs=data["obs"], actions=data["actions"], rewards=data["rewards"],
                           info=info, decision_time=float(data["decision_time"]))
        except (OSError, KeyError, ValueError) as err:
            raise ValueError(f"corrupted trace file {path}: {err}") from err


def transitions(traces: Iterable[Trace], first: Optional[int] = None,
                last: Optional[int] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All (s_t, a_t, s_{t+1}) in chronological order; optionally only the first ``first``
    and the last ``last`` of them (the paper's Acrobot fit: first 2000 + last 3000)."""
    traces = list(traces)
    s = np.concatenate([tr.obs[:-1] for tr in traces])
    a = np.concatenate([tr.actions for tr in traces])
    s2 = np.concatenate([tr.obs[1:] for tr in traces])
    if first is not None or last is not None:
        head, tail = first or 0, last or 0
        if head + tail < len(s):
            idx = np.r_[np.arange(head), np.arange(len(s) - tail, len(s))]
            s, a, s2 = s[idx], a[idx], s2[idx]
    return s, a, s2


class TraceRecorder:
    """Builds the trace of one live test step by step: what ``rollout`` records, and what
    the model-free runner records from inside SB3's own interaction loop."""

    def __init__(self, system: System, s0: np.ndarray):
        self.system = system
        self.obs: list[np.ndarray] = [np.asarray(s0, dtype=np.float32)]
        self.actions: list = []
        self.logged: list[float] = []  # the env's own rewards (a learned reward's traces keep them)
        self.info_steps: list[dict] = []
        self.decision_time = 0.0

    def add(self, action, next_obs: np.ndarray, info: Optional[dict] = None, seconds: float = 0.0,
            reward: float = float("nan")) -> None:
        self.actions.append(action)
        self.logged.append(reward)
        self.obs.append(np.asarray(next_obs, dtype=np.float32))
        if info:
            self.info_steps.append(info)
        self.decision_time += seconds

    def __len__(self) -> int:
        return len(self.actions)

    def trace(self) -> Trace:
        """R(𝒯) comes from the system's batched reward, computed once for the whole trace (a
        learned reward's system: the env's own rewards, as logged)."""
        obs_arr = np.stack(self.obs).astype(np.float32)
        act_arr = np.asarray(self.actions)
        rewards = self.system.trace_rewards(obs_arr[:-1], act_arr, obs_arr[1:], np.asarray(self.logged))
        steps = self.info_steps
        info = {k: np.asarray([d[k] for d in steps]) for k in (steps[0] if steps else {})}
        return Trace(obs=obs_arr, actions=act_arr, rewards=rewards, info=info,
                     decision_time=self.decision_time)


def rollout(policy: Policy, system: System, T: int, seed: int) -> Trace:
    """ROLLOUT(π, p_real, s_1 ~ S_0, T): run the policy for exactly T steps."""
    s = system.reset(seed=seed)
    rec = TraceRecorder(system, s)
    for _ in range(T):
        t0 = time.perf_counter()
        out = policy(s)
        spent = time.perf_counter() - t0
        a, step_info = out
        s, r, terminated = system.step(a)
        if terminated and not system.ignore_termination:
            raise RuntimeError(f"{system.name} terminated before T={T}; set env.ignore_termination")
        rec.add(a, s, step_info, spent, reward=r)
    return rec.trace()
