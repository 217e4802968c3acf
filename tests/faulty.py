"""Fault injection for the end-to-end sweep tests: a real reward function (Acrobot's) that
raises, in the job whose seed is ``GNE_FAULT_SEED``, after ``GNE_FAULT_AFTER`` calls (so
the run has recorded a few episodes and a checkpoint first). Configure it with
``env.reward=tests.faulty:reward``; without the variable it is Acrobot's reward."""
import os
from collections import Counter

from gne.systems.acrobot import reward as acrobot_reward

_calls: Counter = Counter()


def _seed() -> str:
    try:
        from hydra.core.hydra_config import HydraConfig

        for o in HydraConfig.get().overrides.task:
            if str(o).startswith("seed="):
                return str(o)[len("seed="):]
    except (ImportError, ValueError):
        pass
    return ""


def reward(obs, action, next_obs):
    target = os.environ.get("GNE_FAULT_SEED")
    if target is not None:
        seed = _seed()
        _calls[seed] += 1
        if seed == target and _calls[seed] > int(os.environ.get("GNE_FAULT_AFTER", "300")):
            raise RuntimeError(f"injected fault (GNE_FAULT_SEED={target})")
    return acrobot_reward(obs, action, next_obs)
