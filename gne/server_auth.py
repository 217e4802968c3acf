"""``make server AUTH=1``: the tracking server behind MLflow's basic-auth app.

MLflow's own app (``mlflow server --app-name basic-auth``): every request needs a user and
password (HTTP basic auth; ``/health`` and the server's version stay open), a new user may
read every experiment (``default_permission = READ``) and write only what it creates or is
granted. The admin comes from the environment when the auth store is first made
(``MLFLOW_AUTH_ADMIN_USERNAME``, default ``admin``, and ``MLFLOW_AUTH_ADMIN_PASSWORD``,
MLflow's own variables); clients, ``gne.run`` and ``gne.fit`` included, send
``MLFLOW_TRACKING_USERNAME`` / ``MLFLOW_TRACKING_PASSWORD`` (MLflow's client reads them).
The users live in ``<folder>/basic_auth.db``, the app's CSRF secret in ``<folder>/flask.key``.
"""
from __future__ import annotations

import os
import secrets
from pathlib import Path


class AuthError(RuntimeError):
    pass


def auth_env(folder: Path) -> dict[str, str]:
    """The environment of ``mlflow server --app-name basic-auth``: its config file.

    Args:
        folder: the server's state folder; ``basic_auth.ini`` and ``basic_auth.db`` go there.
    Returns:
        ``MLFLOW_AUTH_CONFIG_PATH`` (and the admin's name, ``admin`` unless given).
    Raises:
        AuthError: no admin password in the environment and no auth store made yet.
    """
    db = folder / "basic_auth.db"
    if not db.exists() and not os.environ.get("MLFLOW_AUTH_ADMIN_PASSWORD"):
        raise AuthError("AUTH=1 needs the admin's password in MLFLOW_AUTH_ADMIN_PASSWORD (and optionally "
                        "MLFLOW_AUTH_ADMIN_USERNAME, default admin) to make the users' store")
    ini = folder / "basic_auth.ini"
    ini.write_text("[mlflow]\ndefault_permission = READ\n"
                   f"database_uri = sqlite:///{db}\n"
                   "authorization_function = mlflow.server.auth:authenticate_request_basic_auth\n"
                   "grant_default_workspace_access = false\n")
    ini.chmod(0o600)
    key = folder / "flask.key"  # the auth app's CSRF secret, kept so a restart keeps logged-in clients
    if not key.exists():
        key.write_text(secrets.token_hex(32))
        key.chmod(0o600)
    return {"MLFLOW_AUTH_CONFIG_PATH": str(ini),
            "MLFLOW_AUTH_ADMIN_USERNAME": os.environ.get("MLFLOW_AUTH_ADMIN_USERNAME", "admin"),
            "MLFLOW_FLASK_SERVER_SECRET_KEY": os.environ.get("MLFLOW_FLASK_SERVER_SECRET_KEY",
                                                             key.read_text().strip())}
