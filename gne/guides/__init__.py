"""Guides ξ: model-free policies trained on the model (Dyna-style) that steer the planner."""
from gne.guides.dqn import DQNGuide

__all__ = ["DQNGuide"]
