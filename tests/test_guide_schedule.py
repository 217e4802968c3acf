"""guide.front_steps / guide.front_episodes: the DQN guide's front-loaded schedule (more model
steps in the first trainings, ``steps_per_episode`` after), hash-neutral when off."""
import numpy as np
import pytest
import torch

from gne.config import ConfigError, compose, config_hash
from gne.guides import DQNConfig, DQNGuide
from gne.systems import System
from gne.traces import Trace
from tests.test_guide_explore import ToyEnv, ToyModel, toy_reward

GE = ("explorer=heating", "value=bootstrap", "model=acrobot", "planner=rs")


def test_steps_at_front_loads_the_first_episodes_only():
    cfg = DQNConfig(steps_per_episode=100, front_steps=400, front_episodes=2)
    assert [cfg.steps_at(k) for k in (1, 2, 3, 10)] == [400, 400, 100, 100]
    assert [DQNConfig(steps_per_episode=100).steps_at(k) for k in (1, 5)] == [100, 100]


def test_off_is_hash_neutral_and_on_is_not():
    h = config_hash(compose(*GE))
    assert config_hash(compose(*GE, "guide.front_steps=0", "guide.front_episodes=0")) == h
    assert config_hash(compose(*GE, "guide.front_steps=160000", "guide.front_episodes=5")) != h


@pytest.mark.parametrize("steps,episodes,match", [(-1, 1, "guide.front_steps"), (10, -1, "guide.front_episodes"),
                                                  (10, 0, "guide.front_episodes >= 1")])
def test_bad_schedules_are_refused_naming_the_key(steps, episodes, match):
    with pytest.raises(ConfigError, match=match):
        DQNConfig(front_steps=steps, front_episodes=episodes).check()


def test_the_guide_trains_the_scheduled_steps_from_the_episode_count():
    torch.manual_seed(0)
    system = System(env=ToyEnv(), reward=toy_reward, name="toy")
    obs = np.linspace(-1, 1, 41, dtype=np.float32).reshape(-1, 1)
    trace = Trace(obs=obs, actions=np.zeros(40, dtype=np.int64), rewards=np.zeros(40, np.float32))
    cfg = DQNConfig(steps_per_episode=64, front_steps=256, front_episodes=2, n_envs=4, horizon=5,
                    learning_starts=32, batch_size=16, net_arch=[8])
    guide = DQNGuide(cfg, system, seed=0)
    done = []
    for k in (1, 2, 3):  # the traces an episode's training sees: the random one, then one more each
        stats = guide.learn(ToyModel(), [trace] * k)
        done.append(guide.agent.num_timesteps)
        assert stats["guide_steps"] == (256 if k <= 2 else 64)
    assert np.diff([0, *done]).tolist() == [256, 256, 64]
    # a fresh guide resumed at the third episode trains that episode's steps, not the first's
    late = DQNGuide(cfg, system, seed=0)
    late.learn(ToyModel(), [trace] * 3)
    assert late.agent.num_timesteps == 64
