"""The one-line CLI report of bad input.

:func:`cli` wraps a Hydra entry point so that a :class:`~gne.errors.GneError`, Hydra's own
composition errors (with the key and, for a group yaml without ``defaults:``, the base to
start from) and a tracking server lost mid-run print one or two lines instead of a
traceback (``HYDRA_FULL_ERROR=1`` still shows the whole traceback)::

    def main() -> None:
        sys.argv = normalize_argv(sys.argv)
        gne.cli.cli(_hydra_main)()
"""
from __future__ import annotations

import functools
import os
import re
import sys
import traceback
import typing
from typing import Any, Callable, Optional

from gne.config import BRICKS, Config
from gne.errors import ConfigError, GneError, first_line
from gne.keys import field_names, keys_hint
from gne.process import current_run_id

EXIT_CONFIG = 2  # bad input on the command line (like argparse)
EXIT_ERROR = 1  # anything else that failed with a known cause


def _options(options) -> str:
    # brick schemas live in the groups as base_<name>: they are not choices
    return ", ".join(o for o in (options or []) if not str(o).startswith("base_"))


def _group_base(group: str) -> Optional[type]:
    """The base schema every option of brick ``group`` subclasses (``ModelConfig`` ...)."""

    if group not in BRICKS:
        return None
    base = typing.get_type_hints(Config).get(group)
    return base if isinstance(base, type) else None


def group_bases(group: str) -> list[str]:
    """The schemas stored for brick ``group`` (``base_<name>``), which a yaml of the group
    names in its ``defaults:`` list.

    Args:
        group: a brick group (``model``, ``guide``, ...).

    Returns:
        The names, sorted; empty where none is registered.
    """
    from hydra.core.config_store import ConfigStore

    try:
        names = ConfigStore.instance().list(group)
    except OSError:  # no such group in the store
        return []
    return sorted(n[: -len(".yaml")] for n in names if n.startswith("base_") and n.endswith(".yaml"))


def missing_defaults(group: str, where: str, key: Optional[str] = None) -> str:
    """The fix for a ``group`` yaml written without a ``defaults:`` list: the base to start
    from (one whose schema has ``key``, when one has) and the group's bases.

    Args:
        group: the brick group of the yaml (``model``, ``guide``, ...).
        where: the yaml as Hydra names it (``model/mysys``).
        key: the key the plain base schema refused, if any.

    Returns:
        One line, e.g. ``start model/mysys.yaml with `defaults: [base_mdn]` (...)``.
    """
    from hydra.core.config_store import ConfigStore

    bases = group_bases(group)
    if not bases:
        return f"start {where}.yaml with a `defaults:` list naming its {group} schema"
    store = ConfigStore.instance()
    with_key = [b for b in bases if key is not None and key in store.load(f"{group}/{b}.yaml").node]
    first = (with_key or bases)[0]
    every = f"the {group} bases: {', '.join(bases)}"
    if key is None:
        others = every
    elif len(with_key) == 1:
        others = f"the {group} base with {key!r}; {every}"
    elif with_key:
        others = f"{group} bases with {key!r}: {', '.join(with_key)}; {every}"
    else:
        others = f"{every}; none has {key!r}"
    return f"start {where}.yaml with `defaults: [{first}]` ({others})"


def _key_error(where: str, cause: BaseException) -> str:
    """``where: Key 'k' not in 'Schema' ...`` for an unknown key; where the schema is the
    brick's plain base (the yaml has no ``defaults:`` list), a second line with the fix."""
    why = first_line(getattr(cause, "msg", cause))
    key = getattr(cause, "key", None)
    obj = getattr(cause, "object_type", None)
    group = str(getattr(cause, "full_key", "") or "").split(".")[0]
    base = _group_base(group)
    if base is not None and obj is base:
        keys = ", ".join(field_names(base))
        return (f"{where}: {why}: without a `defaults:` list the yaml gets only the keys every "
                f"{group} has ({keys})\n  {missing_defaults(group, where, key)}")
    return f"{where}: {why}{keys_hint(key, obj)}"


def _where(head: str) -> str:
    """``model/mysys`` from Hydra's ``In 'model/mysys': ConfigKeyError raised while ...``."""
    if head.startswith("In '") and "':" in head:
        return head[len("In '"): head.index("':")]
    return head


_API_URL = re.compile(r"API request to (\S+?) failed")


def store_lost(exc: BaseException) -> Optional[str]:
    """One line for an MLflow tracking server that stopped answering in the middle of a run
    (after the client's own retries, ``gne.store`` HTTP_ENV): the server, and that the same
    command resumes the run; None for any other error.

    Args:
        exc: the exception that ended the run.

    Returns:
        The line (without ``error:``), or None.
    """
    # an error of the store is MLflow's or requests': any other is told without importing them
    if not any(k.__module__.split(".")[0] in ("mlflow", "requests") for k in type(exc).__mro__):
        return None
    import requests

    from gne.store.location import lost_connection, safe_uri

    gone = lost_connection(exc)
    if gone is None:
        return None
    url = None
    match = _API_URL.search(str(exc))
    if match:
        url = match.group(1)
    elif isinstance(gone, requests.RequestException) and gone.request is not None:
        url = gone.request.url
    server = "the tracking server"
    if url:

        server = f"tracking.uri={safe_uri(url.split('/api/', 1)[0])}"
    if isinstance(gone, requests.Timeout):
        how = "no answer in time"
    else:
        how = "connection refused" if "refused" in str(gone).lower() else "no connection"

    run_id = current_run_id()
    if run_id is None:  # lost before this process started a run: nothing of it is stored
        return (f"{server}: the MLflow server stopped answering ({how}); start the server again "
                "and rerun the same command")
    return (f"{server}: the MLflow server stopped answering ({how}); run {run_id} is left "
            "unfinished: start the server again and the same command resumes it from its last "
            "recorded episode")


def permission_denied(exc: BaseException) -> Optional[str]:
    """One line for a tracking server (MLflow's basic-auth app) that refused a write of this
    user, or None.

    Args:
        exc: the exception.
    Returns:
        the line (without ``error:``), or None.
    """
    # by name: a config error's report must not wait for MLflow's import
    mlflow_error = any(c.__name__ == "MlflowException" for c in type(exc).__mro__)
    if mlflow_error and getattr(exc, "error_code", None) in ("PERMISSION_DENIED", "UNAUTHENTICATED"):
        user = os.environ.get("MLFLOW_TRACKING_USERNAME")
        who = f"user {user!r}" if user else "this client (no MLFLOW_TRACKING_USERNAME)"
        why = first_line(getattr(exc, "message", exc))[:200]
        return (f"the tracking server refused {who}: {why} (a user needs EDIT on the experiment to write "
                "into it: ask the server's admin)")
    return None


def bad_input(exc: BaseException) -> Optional[str]:
    """The message of bad input (Hydra's composition errors, OmegaConf's type and key
    errors, a :class:`ConfigError`: :func:`exit_code` 2), or None for any other error.

    Args:
        exc: the exception to report.

    Returns:
        The message (without ``error:``), or None.
    """
    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    if isinstance(exc, MissingConfigException):
        missing = exc.missing_cfg_file or ""
        group, _, name = missing.rpartition("/")
        opts = _options(exc.options)
        if group and opts:
            return f"{group}={name}: no such option (choose from: {opts})"
        return first_line(exc)
    if isinstance(exc, OverrideParseException):
        lines = [ln.strip() for ln in str(exc.message).splitlines() if ln.strip()]
        why = lines[1] if len(lines) > 1 and not lines[1].startswith("See ") else lines[0] if lines else ""
        return f"cannot parse override {exc.override!r}: {why[:200]}"
    if isinstance(exc, ConfigCompositionException):
        # Hydra chains the OmegaConf error of a yaml it merges implicitly (no ``from``)
        cause = exc.__cause__ or exc.__context__
        head = first_line(exc).rstrip(".:")
        if isinstance(cause, MissingConfigException):
            return bad_input(cause)
        where = _where(head)
        if isinstance(cause, (ConfigKeyError, ConfigAttributeError)):
            return _key_error(where, cause)
        if isinstance(cause, OmegaConfBaseException):
            why = first_line(getattr(cause, "msg", cause))
            key = getattr(cause, "full_key", None)
            named = not key or key in why or key in where
            return f"{where}: {why}" if named else f"{where}: {key}: {why}"
        return head
    if isinstance(exc, (ConfigKeyError, ConfigAttributeError)):
        key = getattr(exc, "full_key", None)
        why = first_line(getattr(exc, "msg", exc))
        return (f"{key}: " if key else "") + why + keys_hint(getattr(exc, "key", None),
                                                             getattr(exc, "object_type", None))
    if isinstance(exc, OmegaConfBaseException):
        key = getattr(exc, "full_key", None)
        why = first_line(getattr(exc, "msg", exc))
        return f"{key}: {why}" if key and key not in why else why
    if isinstance(exc, ConfigError):
        return first_line(exc)
    return None


def one_line(exc: BaseException) -> Optional[str]:
    """A message of one or two lines for an error whose cause is known, or None.

    Known are bad input (:func:`bad_input`: exit code 2), a tracking server lost mid-run
    (:func:`store_lost`) and one that refused this user (:func:`permission_denied`): exit code 1.

    Args:
        exc: the exception to report.

    Returns:
        The message (without ``error:``), or None.
    """
    bad = bad_input(exc)  # first: neither of the others can be bad input
    if bad is not None:
        return bad
    lost = store_lost(exc)
    return lost if lost is not None else permission_denied(exc)


def exit_code(exc: BaseException) -> int:
    """The exit status for ``exc``: 2 for bad input, 1 for anything else.

    Args:
        exc: the exception that ended the process.

    Returns:
        :data:`EXIT_CONFIG` or :data:`EXIT_ERROR`.
    """
    return EXIT_CONFIG if bad_input(exc) is not None else EXIT_ERROR




_CLI: dict[str, Any] = {"forced_full_error": False}  # cli() set HYDRA_FULL_ERROR itself


def captured(task: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """Wrap a single-run task function (under ``@hydra.main``) so that its exception reaches
    :func:`cli` without Hydra's ``Error executing job with overrides: [...]`` line first: the
    task returns, and :func:`cli` raises what it raised. Not for multirun tasks (Hydra must
    record a failed job)."""

    @functools.wraps(task)
    def inner(cfg: Any) -> Any:
        try:
            return task(cfg)
        except Exception as exc:  # noqa: BLE001 - re-raised by cli()
            _CLI["raised"] = exc
            return None

    return inner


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
    raise SystemExit(exit_code(exc))


def cli(main_fn: Callable[[], Any]) -> Callable[[], Any]:
    """Wrap a ``@hydra.main`` function: bad input prints ``error: <one line>`` to stderr and
    exits 2 (a :class:`GneError` or a lost tracking server prints its message and exits 1)
    instead of a traceback;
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
            result = main_fn(*args, **kwargs)
            raised = _CLI.pop("raised", None)
            if raised is not None:
                raise raised
            return result
        except Exception as exc:  # noqa: BLE001 - re-raised unless we know the cause
            if full:
                raise
            line = one_line(exc)
            if line is not None:
                print(f"error: {line}", file=sys.stderr)
                sys.exit(exit_code(exc))
            if isinstance(exc, GneError):
                print(f"error: {exc}", file=sys.stderr)
                sys.exit(EXIT_ERROR)
            raise
        finally:
            if not full:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            _CLI["forced_full_error"] = False

    return wrapper
