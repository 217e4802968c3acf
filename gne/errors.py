"""Errors that name their cause, and the one-line CLI report of bad input.

Every error a user can cause (a bad config value, an unreachable store, a run owned by a
live process, a corrupt checkpoint, a reward of the wrong shape) is a :class:`GneError`
whose message says what was wrong and what to do. :func:`cli` wraps the Hydra entry point
so such errors, and Hydra's own composition errors, print one line instead of a traceback
(``HYDRA_FULL_ERROR=1`` still shows the whole traceback)::

    def main() -> None:
        sys.argv = normalize_argv(sys.argv)
        gne.errors.cli(_hydra_main)()
"""
from __future__ import annotations

import functools
import math
import os
import sys
import traceback
from dataclasses import fields, is_dataclass
from typing import Any, Callable, Optional

EXIT_CONFIG = 2  # bad input on the command line (like argparse)
EXIT_ERROR = 1  # anything else that failed with a known cause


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


# -- one-line messages -------------------------------------------------------------------------
def _first_line(text: Any) -> str:
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def _options(options) -> str:
    # brick schemas live in the groups as base_<name>: they are not choices
    return ", ".join(o for o in (options or []) if not str(o).startswith("base_"))


def _keys_of(object_type: Any) -> Optional[str]:
    if object_type is not None and is_dataclass(object_type):
        return ", ".join(f.name for f in fields(object_type) if not f.name.startswith("_"))
    return None


def one_line(exc: BaseException) -> Optional[str]:
    """A one-line message for a config / input error, or None when ``exc`` is not one."""
    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    if isinstance(exc, MissingConfigException):
        missing = exc.missing_cfg_file or ""
        group, _, name = missing.rpartition("/")
        opts = _options(exc.options)
        if group and opts:
            return f"{group}={name}: no such option (choose from: {opts})"
        return _first_line(exc)
    if isinstance(exc, OverrideParseException):
        lines = [ln.strip() for ln in str(exc.message).splitlines() if ln.strip()]
        why = lines[1] if len(lines) > 1 and not lines[1].startswith("See ") else lines[0] if lines else ""
        return f"cannot parse override {exc.override!r}: {why[:200]}"
    if isinstance(exc, ConfigCompositionException):
        cause = exc.__cause__
        head = _first_line(exc).rstrip(".")
        if isinstance(cause, MissingConfigException):
            return one_line(cause)
        if isinstance(cause, (ConfigKeyError, ConfigAttributeError)):
            keys = _keys_of(getattr(cause, "object_type", None))
            why = _first_line(getattr(cause, "msg", cause))
            return f"{head}: {why}" + (f" (valid keys: {keys})" if keys else "")
        if isinstance(cause, OmegaConfBaseException):
            return f"{head}: {_first_line(getattr(cause, 'msg', cause))}"
        return head
    if isinstance(exc, (ConfigKeyError, ConfigAttributeError)):
        keys = _keys_of(getattr(exc, "object_type", None))
        key = getattr(exc, "full_key", None)
        why = _first_line(getattr(exc, "msg", exc))
        return (f"{key}: " if key else "") + why + (f" (valid keys: {keys})" if keys else "")
    if isinstance(exc, OmegaConfBaseException):
        key = getattr(exc, "full_key", None)
        why = _first_line(getattr(exc, "msg", exc))
        return f"{key}: {why}" if key and key not in why else why
    if isinstance(exc, ConfigError):
        return _first_line(exc)
    return None


def describe(exc: BaseException) -> str:
    """``"Type: message"`` (first line), for a run's ``gne.error`` tag and sweep summaries."""
    return f"{type(exc).__name__}: {_first_line(exc) or '(no message)'}"


_CLI = {"forced_full_error": False}  # cli() set HYDRA_FULL_ERROR itself


def full_error_wanted() -> bool:
    """The user asked for whole tracebacks (``HYDRA_FULL_ERROR=1``)."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1" and not _CLI["forced_full_error"]


def exit_with(exc: BaseException) -> None:
    """Report bad input and exit, from places where Hydra would swallow an exception (its
    callbacks turn exceptions into warnings): one line (the whole traceback with
    ``HYDRA_FULL_ERROR=1``), then ``SystemExit`` 2 for config errors, 1 for others."""
    line = one_line(exc)
    if full_error_wanted():
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    else:
        print(f"error: {line if line is not None else exc}", file=sys.stderr)
    sys.stderr.flush()
    raise SystemExit(EXIT_CONFIG if line is not None else EXIT_ERROR)


def cli(main_fn: Callable[[], Any]) -> Callable[[], Any]:
    """Wrap a ``@hydra.main`` function: bad input prints ``error: <one line>`` to stderr and
    exits 2 (a :class:`GneError` prints its message and exits 1) instead of a traceback;
    other exceptions (bugs) keep their full traceback. ``HYDRA_FULL_ERROR=1`` shows the
    traceback of everything."""

    @functools.wraps(main_fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        full = os.environ.get("HYDRA_FULL_ERROR") == "1"
        # Hydra prints a trimmed traceback and exits unless HYDRA_FULL_ERROR is set: set it
        # so the exception reaches us, and format it here
        os.environ["HYDRA_FULL_ERROR"] = "1"
        _CLI["forced_full_error"] = not full
        try:
            return main_fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - re-raised unless we know the cause
            if full:
                raise
            line = one_line(exc)
            if line is not None:
                print(f"error: {line}", file=sys.stderr)
                sys.exit(EXIT_CONFIG)
            if isinstance(exc, GneError):
                print(f"error: {exc}", file=sys.stderr)
                sys.exit(EXIT_ERROR)
            raise
        finally:
            if not full:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            _CLI["forced_full_error"] = False

    return wrapper
