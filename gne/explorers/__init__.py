"""Explorers: turn a guide into n shooting policies ρ_1..ρ_n, one per rollout (batched).

An explorer is called on the n rollout states [n, d_s] and returns n actions, row i drawn
from ρ_i; its ``params`` (temperatures / ε per row, or None) record which one won. Each
module registers its explorer (``gne.bricks.EXPLORERS``) with its config schema.
"""
from gne.explorers.epsgreedy import EpsGreedyExplorer, eps_for
from gne.explorers.heating import HeatingExplorer, heated_probs, temperatures
from gne.explorers.random import Pi0, RandomExplorer

__all__ = ["EpsGreedyExplorer", "HeatingExplorer", "Pi0", "RandomExplorer", "eps_for",
           "heated_probs", "temperatures"]
