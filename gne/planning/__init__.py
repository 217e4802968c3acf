"""Decision-time planning (TRAJOPT): planners and rollout scores, each registered with its
config schema (``gne.bricks.PLANNERS`` / ``VALUES``)."""
from gne.planning.shooting import RandomShooting, trajopt
from gne.planning.values import Bootstrap, TotalReward, bootstrap_value, total_reward

__all__ = ["Bootstrap", "RandomShooting", "TotalReward", "bootstrap_value", "total_reward", "trajopt"]
