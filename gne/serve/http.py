"""``python -m gne.serve.http -m runs:/<id>/actor``: the logged actor over HTTP, every request
checked by gne before any planning, its work bounded.

The same MLflow model ``mlflow models serve`` serves, loaded by MLflow's own loader
(``mlflow.pyfunc.load_model``), on the same protocol (``POST /invocations`` with
``dataframe_split`` / ``dataframe_records`` and ``params``; ``{"predictions": [...]}``;
errors as ``{"error_code": ..., "message": ...}``; ``GET /ping``). MLflow's scoring server
cannot be made to answer as a production endpoint must: it parses and converts the body
before the model sees it (a numeric string becomes a number, an extra column or an
unknown param is dropped with a warning, a missing column gets MLflow's text), it prefixes
every model error with the whole request as a DataFrame (``Failed to predict data ...``)
and echoes an unparsable body in full, it reads a body of any size, its request timeout
answers 504 while the prediction thread plans on, and SIGTERM waits for that thread.
Here, per request: the body's size (``--max-bytes``, before it is read), its rows
(``--max-rows``), then :func:`gne.serve.requests.parse_request`; a time limit
(``--time-limit``, from the request's arrival) stops the work at the next row; one
request plans at a time (an episode's planner carries its state from one to the next).
SIGTERM stops the server within about 2 s: the request in flight stops at its next row.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import threading
import time
from io import StringIO
from typing import Any, Optional

from gne.serve.requests import Limits, RequestError, decode, parse_request

log = logging.getLogger("gne.serve")
HOST = "127.0.0.1"
DRAIN_S = 10.0  # seconds an oversized body is read (and dropped) before the refusal
CODES = {400: "INVALID_PARAMETER_VALUE", 411: "BAD_REQUEST", 413: "REQUEST_LIMIT_EXCEEDED",
         415: "BAD_REQUEST", 500: "INTERNAL_ERROR", 503: "TEMPORARILY_UNAVAILABLE", 504: "DEADLINE_EXCEEDED"}


class Served:
    """A logged gne actor and what a request may ask of it; requests decided one at a time."""

    def __init__(self, actor: Any, limits: Limits):
        self.actor, self.limits = actor, limits
        self.system = actor.cfg.system
        self.lock = threading.Lock()
        self.stopping = threading.Event()

    def clock(self) -> float:
        """``time.perf_counter``, or +inf once the server stops: a request stops at its next row."""
        return math.inf if self.stopping.is_set() else time.perf_counter()

    def answer(self, raw: bytes, content_type: Optional[str], t0: float) -> tuple[int, str]:
        """The response to one request body.

        Args:
            raw: the body (at most ``limits.max_bytes``).
            content_type: its Content-Type.
            t0: its arrival (``time.perf_counter``).
        Returns:
            (HTTP status, JSON text).
        """
        from mlflow.pyfunc.scoring_server import predictions_to_json

        try:
            obs, params = parse_request(decode(raw, content_type), self.system, self.limits)
            stop_at = t0 + self.limits.time_limit_s
            if not self.lock.acquire(timeout=max(0.0, stop_at - time.perf_counter())):
                raise RequestError(f"busy: another request held the actor for the whole time limit "
                                   f"({self.limits.time_limit_s:g} s)", status=503)
            try:
                if self.stopping.is_set():
                    raise RequestError("the server is stopping", status=503)
                frame = self.actor.decide(obs, params, t0, stop_at, self.clock)
            finally:
                self.lock.release()
        except RequestError as err:
            return err.status, error_json(err.status, str(err))
        except Exception as err:  # noqa: BLE001 - a bug: one line to the client, the traceback in the log
            log.exception("request failed")
            return 500, error_json(500, f"internal error: {type(err).__name__}: {str(err).splitlines()[0][:200]}")
        out = StringIO()
        predictions_to_json(frame, out)
        return 200, out.getvalue()


def error_json(status: int, message: str) -> str:
    """MLflow's error body: ``{"error_code": ..., "message": ...}``."""
    return json.dumps({"error_code": CODES.get(status, "BAD_REQUEST"), "message": message})


def make_app(served: Served) -> Any:
    """The ASGI app (Starlette, as MLflow's scoring server is FastAPI on Starlette).

    Args:
        served: the actor and its limits.
    Returns:
        the app: ``GET /ping``, ``/health``, ``/version``; ``POST /invocations``.
    """
    import anyio
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import Response
    from starlette.routing import Route

    limit = served.limits.max_bytes

    async def refuse(request: Request, t0: float, status: int, message: str) -> Response:
        # an oversized body is read and dropped (never kept), for at most DRAIN_S, so
        # that a client that sends it all before reading gets the answer; then the connection closes
        async for _ in request.stream():
            if time.perf_counter() - t0 > DRAIN_S:
                break
        return Response(error_json(status, message), status_code=status, media_type="application/json",
                        headers={"Connection": "close"})

    async def invocations(request: Request) -> Response:
        t0 = time.perf_counter()
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > limit):
            why = f"{length[:20]} bytes" if length.isdigit() else f"bad Content-Length {length[:20]!r}"
            return await refuse(request, t0, 413 if length.isdigit() else 400,
                                f"request body of {why}: at most {limit} bytes (--max-bytes)")
        body = bytearray()
        async for chunk in request.stream():
            body += chunk
            if len(body) > limit:
                return await refuse(request, t0, 413, f"request body over {limit} bytes (--max-bytes)")
        status, text = await anyio.to_thread.run_sync(served.answer, bytes(body),
                                                      request.headers.get("content-type"), t0)
        return Response(text, status_code=status, media_type="application/json")

    async def ping(request: Request) -> Response:
        return Response("\n", status_code=200, media_type="application/json")

    async def version(request: Request) -> Response:
        import mlflow

        return Response(mlflow.__version__, status_code=200, media_type="application/json")

    return Starlette(routes=[Route("/invocations", invocations, methods=["POST"]),
                             Route("/ping", ping), Route("/health", ping), Route("/version", version)])


def load(model_uri: str, limits: Limits) -> Served:
    """The logged actor, loaded by MLflow's loader.

    Args:
        model_uri: ``runs:/<id>/actor``, ``models:/<name>/<version>`` or a local folder.
        limits: what a request may ask.
    Returns:
        the :class:`Served` actor; RequestError when the model is no gne actor.
    """
    import mlflow

    from gne.serve.actor_model import ActorModel

    model = mlflow.pyfunc.load_model(model_uri)
    actor = model.unwrap_python_model()
    if not isinstance(actor, ActorModel):
        raise RequestError(f"{model_uri} is a {type(actor).__name__}, not a gne actor (actor/ of a gne run)")
    return Served(actor, limits)


def serve(served: Served, host: str = HOST, port: int = 5000) -> None:
    """Serve until SIGTERM / SIGINT (then within about 2 s)."""
    import uvicorn

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: Any) -> None:
            served.stopping.set()
            super().handle_exit(sig, frame)

    Server(uvicorn.Config(make_app(served), host=host, port=port, workers=1, timeout_graceful_shutdown=2,
                          log_level="info")).run()


def main(argv: Optional[list[str]] = None) -> int:
    """The command line (``--help`` lists the options)."""
    d = Limits()
    ap = argparse.ArgumentParser(prog="python -m gne.serve.http", description=__doc__.split("\n\n")[0],
                                 add_help=False)
    ap.add_argument("--help", action="help", help="show this help and exit")
    ap.add_argument("-m", "--model-uri", required=True, help="runs:/<id>/actor, models:/<name>/<version>")
    ap.add_argument("-h", "--host", default=HOST, help=f"interface (default {HOST}: this machine only)")
    ap.add_argument("-p", "--port", type=int, default=5000)
    ap.add_argument("--max-rows", type=int, default=d.max_rows, help=f"rows per request (default {d.max_rows})")
    ap.add_argument("--max-bytes", type=int, default=d.max_bytes,
                    help=f"request body size (default {d.max_bytes})")
    ap.add_argument("--time-limit", type=float, default=d.time_limit_s,
                    help=f"seconds per request from its arrival (default {d.time_limit_s:g})")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        limits = Limits(args.max_rows, args.max_bytes, args.time_limit)
        limits.check()
        served = load(args.model_uri, limits)
    except Exception as err:  # noqa: BLE001 - one line: a bad option, an unreadable model
        print(f"error: {str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__}",
              file=sys.stderr)
        return 2
    serve(served, args.host, args.port)
    return 0


if __name__ == "__main__":
    sys.exit(main())
