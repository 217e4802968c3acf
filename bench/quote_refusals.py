"""What the served actor answers each bad request, quoted: one line of gne's reason each.

    .venv/bin/python bench/quote_refusals.py

Fits a small actor with ``gne.fit`` on random Acrobot logs (bench_serve.py's), serves it with
``python -m gne.serve.http`` on 127.0.0.1 under small limits (200 rows, 20 000 bytes, 0.1 s a
request), sends each bad request of the list below and prints, per request,
``status | the answer's first 200 characters | the answer's length``. Nothing is asserted
(tests/test_serve_http.py does): this is the record of what a client reads.
"""
from __future__ import annotations

import json
import os
import tempfile
import urllib.error
import urllib.request
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from bench_serve import OBS, fit_actor  # noqa: E402

from gne.serve.local import serve, stop  # noqa: E402

LIMITS = ("--max-rows", "200", "--max-bytes", "20000", "--time-limit", "0.1")
ONE = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0]


def split(rows: list, columns: list[str] = OBS, **params) -> bytes:
    body: dict = {"dataframe_split": {"columns": columns, "data": rows}}
    if params:
        body["params"] = params
    return json.dumps(body).encode()


BAD: list[tuple[str, bytes]] = [
    ("wrong number of observables (5 named)", split([ONE[:5]], OBS[:5])),
    ("wrong number of values (5 for 6 columns)", split([ONE[:5]])),
    ("a string value", split([[*ONE[:5], "abc"]])),
    ('a numeric string "0.5"', split([[*ONE[:5], "0.5"]])),
    ("an empty body", b""),
    ("{}", b"{}"),
    ("a negative deadline", split([ONE], deadline_ms=-1)),
    ("a typo'd parameter deadlin_ms", split([ONE], deadlin_ms=5)),
    ("an extra column", split([[*ONE, 0.0]], [*OBS, "extra"])),
    ("NaN", b'{"dataframe_split": {"columns": ["cos1"], "data": [[NaN]]}}'),
    ("an out-of-bounds observation (cos1 = 3)", split([[3.0, *ONE[1:]]])),
    ("a 10 MB body", b"x" * 10_000_000),
    ("too many rows (201)", split([ONE] * 201)),
    ("over the time limit (200 rows, 0.1 s)", split([ONE] * 200, seed=4)),
]


def post(url: str, data: bytes) -> tuple[int, str]:
    """(status, the answer's text) of one POST."""
    req = urllib.request.Request(url, data=data, method="POST", headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as resp:
            return resp.status, resp.read().decode()
    except urllib.error.HTTPError as err:
        return err.code, err.read().decode()


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        res, uri = fit_actor(folder, 16, 4)
        server, url = serve(res.actor_uri, uri, folder / "serve.log", extra=LIMITS)
        try:
            print(f"gne.serve.http {' '.join(LIMITS)}; status | answer[:200] | len(answer)")
            for what, data in BAD:
                status, text = post(url, data)
                print(f"{what}: {status} | {text[:200]} | {len(text)}", flush=True)
        finally:
            stop(server)


if __name__ == "__main__":
    main()
