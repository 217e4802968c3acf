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


def test_mrcp_is_T_times_the_first_good_episode():
    # τ:          0    1    2    3    4    5    6    7    8    9   10
    mr = [0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 2.4, 2.5, 2.5, 2.6, 2.6]
    # centred 5-episode means (full windows only, τ = 2..8):
    #   τ=2: (0.1+0.3+0.6+1.0+1.5)/5 = 0.70   τ=3: 1.08   τ=4: 1.50   τ=5: 1.88
    #   τ=6: 2.18   τ=7: 2.40   τ=8: 2.52
    # r̄ = 1.8: τ* = 5, so episodes 0..4 (the random one and four learning episodes) are spent
    # before it: MRCP = 5·T = 1000 steps for T = 200
    assert mrcp(mr, 1.8, T=200) == 1000.0
    assert mrcp(mr, 1.9, T=200) == 1200.0  # τ* = 6
    assert mrcp(mr, 2.45, T=1000) == 8000.0  # the last full window, τ = N−2 = 8
    assert mrcp(mr, 2.6, T=200) == math.inf  # τ = 9, 10 have no full window: never
    assert mrcp(mr, 0.0, T=200) == 400.0  # above from the start: the first full window, τ = 2
    assert mrcp([5.0, 5.0, 5.0, 5.0], 1.0, T=1) == math.inf  # N = 3: no full window


def reference_mrcp(mr, rbar, T):
    """The reference's rule (mbrltools leaderboard.mrcp_score), T-step episodes: zero-padded
    centred windows (np.convolve mode='same'), the steps of the episodes before the first one
    above r̄."""
    good = np.flatnonzero(np.convolve(mr, np.ones(5) / 5, mode="same") > rbar)
    return math.inf if len(good) == 0 else T * int(good[0])


def test_mrcp_matches_the_reference_but_for_its_zero_padded_first_two_windows():
    rng = np.random.default_rng(0)
    differ = 0
    for _ in range(2000):  # non-negative curves (every system's reward here is >= 0)
        N = int(rng.integers(4, 30))
        mr = np.cumsum(rng.uniform(0.0, 0.4, N + 1)) * rng.uniform(0.2, 1.0)
        rbar = float(rng.uniform(0.0, 3.0))
        ref, ours = reference_mrcp(mr, rbar, 200), mrcp(mr, rbar, 200)
        if ref in (0, 200):  # the reference's τ* = 0 or 1: a partial window at the start
            assert ours == 400
            differ += 1
        else:
            assert ours == ref
    assert 0 < differ < 2000  # both cases occurred
    # a curve above r̄ from the random episode on: the reference says 0 steps, we say 2T
    assert reference_mrcp([2.0] * 6, 1.0, 200) == 0 and mrcp([2.0] * 6, 1.0, 200) == 400


def test_ci90_hand_computed():
    m, ci = mean_ci90([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5
    assert ci == pytest.approx(Z90 * np.std([1, 2, 3, 4], ddof=1) / 2)
    assert ci == pytest.approx(1.6448536 * 1.2909944 / 2)
    assert math.isnan(mean_ci90([2.0])[1]) and mean_ci90([2.0])[0] == 2.0
    assert mean_ci90([1.0, math.inf]) == (math.inf, math.inf)
