import math

import numpy as np
import pytest
import torch

from gne.metrics import Z90, mar, mean_ci90, mrcp
from gne.systems.acrobot import reward


def obs_from_angles(t1, t2):
    t1, t2 = torch.as_tensor(t1), torch.as_tensor(t2)
    z = torch.zeros_like(t1)
    return torch.stack([torch.cos(t1), torch.sin(t1), torch.cos(t2), torch.sin(t2), z, z], -1)


def test_acrobot_reward_is_tip_height():
    t1 = torch.tensor([0.0, math.pi, 0.3, -1.2])
    t2 = torch.tensor([0.0, 0.0, 0.5, 2.0])
    nxt = obs_from_angles(t1, t2)
    r = reward(torch.zeros_like(nxt), torch.zeros(4), nxt)
    expected = 2 - torch.cos(t1) - torch.cos(t1 + t2)
    assert torch.allclose(r, expected, atol=1e-6)
    assert r[0].item() == pytest.approx(0.0, abs=1e-6)  # hanging
    assert r[1].item() == pytest.approx(4.0, abs=1e-6)  # upright


def test_mar_is_mean_of_last_half():
    mr = [100.0] + list(range(1, 11))  # τ = 0 (random) .. 10
    assert mar(mr) == pytest.approx(np.mean([6, 7, 8, 9, 10]))
    assert mar([9.0, 1.0, 2.0, 3.0]) == pytest.approx(3.0)  # N = 3: last ⌊3/2⌋ = 1 episode


def test_mrcp_counts_steps_including_random_episode():
    mr = [0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    # centred 5-averages at τ = 2..5: 1.0, 1.4, 1.8, 2.0 -> first > 1.5 is τ = 4,
    # reached after episodes 0..4, i.e. 5 episodes of T steps
    assert mrcp(mr, 1.5, T=200) == 200 * 5
    assert mrcp(mr, 1.8, T=10) == 10 * 6  # strictly above: τ = 4 (1.8) does not count
    assert mrcp(mr, 3.0, T=200) == math.inf
    assert mrcp([5.0, 5.0], 1.0, T=1) == math.inf  # no full window


def test_ci90_hand_computed():
    m, ci = mean_ci90([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5
    assert ci == pytest.approx(Z90 * np.std([1, 2, 3, 4], ddof=1) / 2)
    assert ci == pytest.approx(1.6448536 * 1.2909944 / 2)
    assert math.isnan(mean_ci90([2.0])[1]) and mean_ci90([2.0])[0] == 2.0
    assert mean_ci90([1.0, math.inf]) == (math.inf, math.inf)
