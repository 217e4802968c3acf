"""Errors that name their cause: the one hierarchy of gne, rooted at :class:`GneError`.

Every error a user can cause (a bad config value, an unreachable store, a run owned by a
live process, a corrupt checkpoint, a reward of the wrong shape) is a :class:`GneError`
whose message says what was wrong and what to do; :mod:`gne.cli` turns them (and Hydra's
own composition errors) into one or two lines on the command line. This module imports
nothing of gne: every layer may raise these.
"""
from __future__ import annotations

import math
from typing import Any


class GneError(Exception):
    """An error with a known cause; its message is meant to be read by a person."""


class ConfigError(GneError, ValueError):
    """A config value out of range, or bricks that do not fit together; the message names
    the key."""


class BrickError(ConfigError):
    """A brick that cannot be built for this config or system; the message says why."""


class StoreError(GneError):
    """The MLflow store cannot be reached or written."""


class OwnerError(GneError):
    """The run is RUNNING and owned by a live process: a second writer is refused."""


class OwnerLost(OwnerError):
    """This process lost its run to another one (which took it over after our heartbeat
    went stale); it stops without writing."""


class ResumeError(GneError):
    """A run cannot be resumed: its checkpoint or a trace is missing, corrupt or does not
    fit the system. The run is left as it was."""


class RewardError(GneError):
    """A reward function returns the wrong shape or dtype, or raises on a batch."""


class NonFiniteLoss(GneError):
    """NaN / inf in a training loss: the run must end FAILED, never FINISHED with garbage."""

    def __init__(self, episode: int, name: str, value: float):
        super().__init__(f"episode {episode}: {name} is {value} (non-finite); the run stops")
        self.episode, self.name, self.value = episode, name, value


class JobKilled(Exception):
    """A multirun job stopped by SIGTERM: raised (as an ``Exception``, so Hydra records the
    job as failed and the sweep goes on) after its run was marked KILLED."""


def check_finite(episode: int, name: str, value: float) -> float:
    """``value`` unless it is NaN / inf, else :class:`NonFiniteLoss` naming the episode and
    the loss (call it on every model / guide loss you report)."""
    if not math.isfinite(float(value)):
        raise NonFiniteLoss(episode, name, float(value))
    return value


def first_line(text: Any) -> str:
    """The first non-blank line of ``text``, stripped."""
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def describe(exc: BaseException) -> str:
    """``"Type: message"`` (first line), for a run's ``gne.error`` tag and sweep summaries."""
    return f"{type(exc).__name__}: {first_line(exc) or '(no message)'}"
