"""Any dm_control suite task as a gymnasium env: ``DMC-v0`` with ``task="<domain>/<task>"``.

``env=dmc env.task=reacher/easy`` runs the suite's ``reacher``/``easy``. The observation is
the suite's observation dict flattened in its own order (``observation_spec()``: e.g.
pendulum's [orientation (cos, sin), velocity]), float32; the action is a Box of the suite's
``action_spec()`` bounds, clipped to them as the physics' control range; the reward is the
suite's own, returned by ``step`` (gne learns it from the traces: ``reward: logged``). The
episode length is gne's T: the suite's own time limit is switched off (task kwarg
``time_limit=inf``), the env never truncates by itself and terminates only where the task
does. ``reset(seed=s)`` reseeds the task's random state, so a seed fixes the start state.

Importing this module registers ``DMC-v0``, so the config id ``gne.systems.dmc:DMC-v0``
works with ``gymnasium.make`` on its own. :class:`~gne.systems.cartpole.CartpoleSwingupEnv`
is this wrapper on ``cartpole/swingup`` with the paper's observation order.
"""
from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from gne.errors import ConfigError

ENV_ID = "DMC-v0"


def load_task(task: str) -> Any:
    """The suite's environment of ``"<domain>/<task>"``, its time limit off.

    Args:
        task: e.g. ``"pendulum/swingup"`` (``dm_control.suite.ALL_TASKS`` lists them).
    Returns:
        the ``dm_control.rl.control.Environment``.
    Raises:
        ConfigError: not a suite task, in one line with the domain's tasks.
    """
    from dm_control import suite  # imported here: loading MuJoCo is slow-ish

    domain, sep, name = task.partition("/")
    if not sep or (domain, name) not in suite.ALL_TASKS:
        known = sorted(f"{d}/{t}" for d, t in suite.ALL_TASKS if d == domain)
        hint = f"{domain}'s tasks: {', '.join(known)}" if known else (
            f"domains: {', '.join(sorted({d for d, _ in suite.ALL_TASKS}))}")
        raise ConfigError(f"env.task={task!r} is not a dm_control suite task '<domain>/<task>' ({hint})")
    # time_limit is the suite task's argument (passing it in environment_kwargs clashes)
    return suite.load(domain, name, task_kwargs={"time_limit": float("inf")})


class DMCEnv(gym.Env):
    """A dm_control suite task with gymnasium's API (see the module docstring).

    Args:
        task: ``"<domain>/<task>"``.
        render_mode: None (nothing renders).
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(self, task: str = "pendulum/swingup", render_mode: Optional[str] = None):
        if render_mode is not None:
            raise ValueError(f"{type(self).__name__} does not render (render_mode={render_mode!r})")
        self.task = task
        self._dm = load_task(task)
        spec = self._dm.action_spec()
        self._lo = np.asarray(spec.minimum, dtype=np.float64) * np.ones(spec.shape)
        self._hi = np.asarray(spec.maximum, dtype=np.float64) * np.ones(spec.shape)
        self._shape = spec.shape
        self.action_space = gym.spaces.Box(self._lo.astype(np.float32), self._hi.astype(np.float32),
                                           dtype=np.float32)
        width = self.obs_width()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self._dm.control_timestep()))}

    def obs_width(self) -> int:
        """The width of the flat observation."""
        return sum(int(np.prod(s.shape)) for s in self._dm.observation_spec().values())

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._dm

    def _convert(self, observation) -> np.ndarray:
        """The suite's observation dict as one float32 vector, in the dict's order."""
        return np.concatenate([np.asarray(v, dtype=np.float32).reshape(-1) for v in observation.values()])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._dm.task.random.seed(seed)
        ts = self._dm.reset()
        return self._convert(ts.observation), {}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(self._shape), self._lo, self._hi)
        ts = self._dm.step(u)
        return self._convert(ts.observation), float(ts.reward), bool(ts.last()), False, {}

    def close(self):
        self._dm.close()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:DMCEnv")
