"""gne — the guide and the explorer: resource-limited iterated batch model-based RL."""
import os

# physics-only dm_control use: no display here, other GL backends warn or fail at exit
os.environ.setdefault("MUJOCO_GL", "disable")

__version__ = "0.1.0"
