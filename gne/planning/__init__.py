"""Decision-time planning: TRAJOPT random shooting with per-rollout shooting policies."""
from gne.planning.shooting import Plan, bootstrap_value, total_reward, trajopt

__all__ = ["Plan", "bootstrap_value", "total_reward", "trajopt"]
