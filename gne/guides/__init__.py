"""Guides ξ: model-free policies trained on the model (Dyna-style) that steer the planner.

Each module registers its guide (``gne.bricks.GUIDES``) with its config schema.
"""
from gne.guides.dqn import DQNConfig, DQNGuide

__all__ = ["DQNConfig", "DQNGuide"]
