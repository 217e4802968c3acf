"""The JAX side of ``guide=sac_sbx`` (gne/guides/sac_sbx.py): SBX's SAC, SB3's API on JAX, whose
gradient steps of one training call run as one compiled XLA loop (docs/guide_profile.md "SBX":
2.55× LeanSAC per CPU-second for the guide's ``learn()`` at conf/guide/sac.yaml's 20 steps a call).

Needs the ``sbx`` extra (``pip install -e '.[sbx]'``); this module registers no brick and is
imported only when the guide is built (gne/registry.py: ``LAZY_MODULES``). What differs from
LeanSAC (``guide=sac``), so its runs are their own:

* SBX's SAC: flax networks with flax's initialisation, optax's Adam, α's step after the
  actor's (SB3: before the critics'), the critics' target from the actor before this step's
  update, and one JAX key for the update's noise;
* the target critics: SBX makes a Polyak step after every gradient step; here, as SB3 reads
  ``target_update_interval`` (tested against the step's index within a call), a call of
  ``gradient_steps`` steps makes ⌈gradient_steps / target_update_interval⌉ Polyak steps of
  ``tau``, applied at the end of the call (SB3: after steps 0, k, 2k, …);
* the planner reads the guide as torch (n rows, L times a decision): after every ``learn()``
  the flax parameters are copied into an SB3 ``SACPolicy`` of the same shape (:func:`mirror`),
  whose arithmetic is SB3's; it equals SBX's own forward to float32 rounding.

XLA's flags ask for one CPU thread unless the user's ``XLA_FLAGS`` say otherwise before jax
is first imported, but its pool's size is ``guide.xla_threads`` (:func:`start_xla`; the
``sac_sbx`` preset: 1); JAX picks its own device (the torch mirror follows ``device``).
"""
from __future__ import annotations

import contextlib
import io
import logging
import math
import os

# before jax is imported: one XLA CPU thread, as gne's torch default (a user's XLA_FLAGS wins)
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import jax  # noqa: E402

# jax reports every accelerator plugin it does not find (TPU, ...) at INFO: not news in a run's log
logging.getLogger("jax._src.xla_bridge").setLevel(logging.WARNING)
import numpy as np  # noqa: E402
import optax  # noqa: E402
import sbx  # noqa: E402
import torch  # noqa: E402
from sbx.common.type_aliases import RLTrainState  # noqa: E402
from stable_baselines3.sac.policies import SACPolicy  # noqa: E402

from gne.config import ConfigError  # noqa: E402

_pool: int | None = None  # the xla_threads this process's XLA CPU client was started with


def start_xla(threads: int) -> None:
    """Start this process's XLA CPU client with a thread pool of ``threads`` (0: XLA's own
    size, the process's CPU count). XLA sizes its pool from the CPU affinity and its flags do
    not bound it; its matrix products split over the pool, so the pool's size is in the
    bits, and two of its threads spun ≈ 100 CPU-s each over a Cartpole seed. For threads > 0
    the client starts while this thread's affinity is narrowed to that many CPUs; the threads
    it made then get the process's CPUs back. Once a process: a second size is an error.

    Args:
        threads: ``guide.xla_threads``.
    Raises:
        ConfigError: the client was started with another size.
    """
    global _pool
    if _pool is not None:
        if _pool != threads:
            raise ConfigError(f"guide.xla_threads={threads}: this process's XLA client was started "
                              f"with xla_threads={_pool} (once a process; run them apart)")
        return
    mask = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
    if threads == 0 or len(mask) <= threads:
        jax.devices("cpu")
    else:
        before = set(os.listdir("/proc/self/task"))
        os.sched_setaffinity(0, set(sorted(mask)[:threads]))
        try:
            jax.devices("cpu")
        finally:
            for tid in set(os.listdir("/proc/self/task")) - before:
                with contextlib.suppress(OSError):  # a thread that has exited meanwhile
                    os.sched_setaffinity(int(tid), mask)
            os.sched_setaffinity(0, mask)
    _pool = threads


class SBXSAC(sbx.SAC):
    """SBX's SAC with the target critics updated as SB3 counts ``target_update_interval``
    (see the module docstring); everything else is SBX's."""

    def __init__(self, *args, target_update_interval: int = 1, **kwargs):
        self.target_update_interval = int(target_update_interval)
        super().__init__(*args, **kwargs)

    @staticmethod
    def soft_update(tau: float, qf_state: RLTrainState) -> RLTrainState:  # type: ignore[override]
        # SBX's per-step target update (a jitted function there): train() makes it instead
        return qf_state

    def train(self, gradient_steps: int, batch_size: int) -> None:
        super().train(gradient_steps, batch_size)
        k = math.ceil(gradient_steps / self.target_update_interval)  # SB3's steps 0, k, 2k, ...
        qf = self.policy.qf_state
        target = qf.target_params
        for _ in range(k):
            target = optax.incremental_update(qf.params, target, self.tau)
        self.policy.qf_state = qf.replace(target_params=target)


def _linears(module: torch.nn.Module) -> list[torch.nn.Linear]:
    return [m for m in module.modules() if isinstance(m, torch.nn.Linear)]


def _dense(params: dict) -> list[dict]:
    """A flax module's Dense layers in creation order (Dense_0, Dense_1, ...)."""
    return [params[f"Dense_{i}"] for i in range(len(params))]


def _copy(linear: torch.nn.Linear, dense: dict, index: tuple = ()) -> None:
    kernel, bias = np.asarray(dense["kernel"])[index], np.asarray(dense["bias"])[index]
    with torch.no_grad():
        linear.weight.copy_(torch.as_tensor(kernel.T.copy()))
        linear.bias.copy_(torch.as_tensor(bias.copy()))


def mirror(agent: SBXSAC, policy: SACPolicy | None, device: torch.device) -> SACPolicy:
    """The agent's actor and critics copied into an SB3 (torch) ``SACPolicy`` of the same shape.

    Args:
        agent: the SBX SAC.
        policy: the mirror to copy into, or None to build one.
        device: where the mirror lives.
    Returns:
        The mirror, in eval mode; its ``actor`` and ``critic`` are what the guide reads.
    """
    if policy is None:
        policy = SACPolicy(agent.observation_space, agent.action_space, lambda _: 0.0,
                           net_arch=list(agent.policy.net_arch_pi)).to(device)
        policy.set_training_mode(False)
    actor = agent.policy.actor_state.params["params"]
    layers = _dense(actor)  # hidden layers, then the mean head, then the log σ head
    torch_actor: list = _linears(policy.actor.latent_pi) + [policy.actor.mu, policy.actor.log_std]
    for lin, dense in zip(torch_actor, layers, strict=True):
        _copy(lin, dense)
    (vmapped,) = agent.policy.qf_state.params["params"].values()  # the critics, stacked on axis 0
    critic_layers = _dense(vmapped)
    for j, qf in enumerate(policy.critic.q_networks):
        for lin, dense in zip(_linears(qf), critic_layers, strict=True):
            _copy(lin, dense, (j,))
    return policy


def ent_coef(agent: SBXSAC) -> float:
    """α now (learned or fixed)."""
    state = agent.ent_coef_state
    return float(state.apply_fn({"params": state.params}))


def state(agent: SBXSAC, with_buffer: bool) -> dict:
    """The agent's checkpoint: SBX's zip (policy, optimisers, α, counters), its JAX key (which
    ``load`` does not restore) and, when kept, the replay buffer."""
    zipped = io.BytesIO()
    agent.save(zipped)
    buf = None
    if with_buffer:
        b = io.BytesIO()
        agent.save_replay_buffer(b)
        buf = b.getvalue()
    return {"sbx": zipped.getvalue(), "key": np.asarray(agent.key).tolist(), "buffer": buf}


def load(blob: dict) -> SBXSAC:
    """An agent from :func:`state`'s checkpoint, exactly as it was saved."""
    agent = SBXSAC.load(io.BytesIO(blob["sbx"]), device="cpu")
    agent.key = jax.numpy.asarray(np.asarray(blob["key"], dtype=np.uint32))
    if blob.get("buffer") is not None:
        agent.load_replay_buffer(io.BytesIO(blob["buffer"]))
    return agent
