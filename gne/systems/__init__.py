"""Systems: a gymnasium env with fixed-length episodes plus how its reward is known.

A system is named in config by a gymnasium id and its reward: the import path of a batched
torch function, or ``logged`` (the env's own reward, learned from the traces so far:
:mod:`gne.systems.reward`). Any dm_control suite task runs through :mod:`gne.systems.dmc`,
so a new system needs no change inside ``gne/``.
"""
from gne.systems.base import System, make_system
from gne.systems.reward import load_callable

__all__ = ["System", "load_callable", "make_system"]
