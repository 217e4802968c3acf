"""Explorers: turn a guide into n shooting policies ρ_1..ρ_n, one per rollout (batched).

An explorer is called on the n rollout states [n, d_s] and returns n actions, row i drawn
from ρ_i; its ``params`` (temperatures / ε per row, or None) record which one won.
"""
from gne.explorers.base import RandomExplorer, make_explorer
from gne.explorers.epsgreedy import EpsGreedyExplorer, eps_for
from gne.explorers.heating import HeatingExplorer, heated_probs, temperatures

__all__ = ["EpsGreedyExplorer", "HeatingExplorer", "RandomExplorer", "eps_for", "heated_probs",
           "make_explorer", "temperatures"]
