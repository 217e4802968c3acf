"""Systems: a gymnasium env with fixed-length episodes plus a batched torch reward.

A system is named in config by a gymnasium id and the import path of its reward, so a new
system needs no change inside ``gne/``.
"""
from gne.systems.base import System, load_callable, make_system

__all__ = ["System", "load_callable", "make_system"]
