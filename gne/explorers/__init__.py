"""Explorers: turn a guide into n shooting policies ρ_1..ρ_n, one per rollout (batched)."""
from gne.explorers.base import RandomExplorer, make_explorer

__all__ = ["RandomExplorer", "make_explorer"]
