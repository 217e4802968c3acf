"""The MLflow UI as a newcomer meets it, checked in a real browser (headless Chromium).

What ``make ui`` does on a fresh clone, in a fresh store (a temporary sqlite file, so the
project's own store is untouched): restore the committed run archive and write each paper
artifact's summary runs, serve ``mlflow ui`` on 127.0.0.1, then open in Debian's
``chromium`` (driven over the DevTools protocol):

- the landing address ``make ui`` prints (and the README gives): Table 1's experiment in
  MLflow's model-training runs view, not the GenAI page;
- every artifact's experiment (``gne/table1``, … one per committed ``<stem>.rows.json``): each
  row of the committed ``<stem>.md`` must be a run there, its MAR / MRCP cells as the table
  prints them and its ``mar`` metric equal to the table's to three digits; no run name may be
  cut (the name column shows each whole);
- the chart view (one click) of Table 1 and Table 6: ``mean_reward`` charts, every row.

A missing row or a differing number fails the check. Screenshots go to
``bench/results/ui_landing.png``, ``ui_table1_chart.png``, ``ui_table6_chart.png``.

    .venv/bin/python bench/ui_check.py [--port 5077] [--store DIR] [--results DIR]

Exits 0 when every check holds, 1 when one fails, 2 (skipped, and says so) without
``chromium`` (``apt-get install -y chromium``) or the ``websockets`` package.
"""
from __future__ import annotations

import argparse
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any, Optional

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's gne, whatever the environment installed
RESULTS = ROOT / "bench" / "results"
SKIP = 2


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return True
        except OSError:
            pass
        time.sleep(0.5)
    return False


def _by_text(text: str, within: str) -> str:
    """JavaScript for the last element matching the CSS selector ``within`` whose text is ``text``."""
    return (f"[...document.querySelectorAll({json.dumps(within)})]"
            f".filter(e => e.innerText && e.innerText.trim() === {json.dumps(text)}).pop()")


class Browser:
    """Headless Chromium and one page of it, over the DevTools protocol."""

    def __init__(self, exe: str, profile: Path):
        from websockets.sync.client import connect

        port = free_port()
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             f"--remote-debugging-port={port}", f"--user-data-dir={profile}",
             "--window-size=1600,1000", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if not wait_http(f"http://127.0.0.1:{port}/json/version", 60):
            self.close()
            raise RuntimeError("chromium opened no DevTools port within 60 s")
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list") as r:
            page = next(t for t in json.load(r) if t["type"] == "page")
        self.ws = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=30)
        self.next_id = 0

    def call(self, method: str, **params: Any) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:  # events arrive in between: skip to our answer
            msg = json.loads(self.ws.recv(timeout=120))
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def eval(self, expr: str) -> Any:
        return self.call("Runtime.evaluate", expression=expr, returnByValue=True)["result"].get("value")

    def open(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def wait_text(self, needle: str, seconds: float = 60) -> str:
        """The page's text once it contains ``needle`` (or whatever it shows after ``seconds``)."""
        end = time.monotonic() + seconds
        text = ""
        while time.monotonic() < end:
            text = self.eval("document.body ? document.body.innerText : ''") or ""
            if needle in text:
                return text
            time.sleep(1)
        return text

    def find(self, text: str, within: str = "*", seconds: float = 30) -> bool:
        """Wait until an element matching ``within`` shows exactly ``text``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.eval(f"!!({_by_text(text, within)})"):
                return True
            time.sleep(0.5)
        return False

    def click(self, text: str, within: str = "*", seconds: float = 30, css: Optional[str] = None) -> bool:
        """Click (pressed and released mouse, as a user does: the UI's menus ignore a
        scripted element.click()) the last element matching ``within`` that shows ``text``,
        or the first matching the selector ``css``."""
        target = f"document.querySelector({json.dumps(css)})" if css else _by_text(text, within)
        if css is None and not self.find(text, within, seconds):
            return False
        xy = self.eval(f"(() => {{ const e = {target}; if (!e) return null; e.scrollIntoView({{block: 'center'}}); "
                       "const r = e.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()")
        if not xy:
            return False
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=xy[0], y=xy[1], button="left", clickCount=1)
        time.sleep(1)
        return True

    def escape(self) -> None:
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key="Escape", code="Escape", windowsVirtualKeyCode=27)
        time.sleep(1)

    def headers(self) -> list[str]:
        return self.eval("[...new Set([...document.querySelectorAll('[role=columnheader]')]"
                         ".map(e => e.innerText.trim()).filter(Boolean))]") or []

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:  # noqa: BLE001 - closing what may never have opened
            pass
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def ui_urls(base: str) -> dict[str, str]:
    """Experiment name -> its address, as ``make ui`` prints them, from a serving UI."""
    from gne.report.summary import VIEW_KEY
    from gne.report.ui import ML_VIEW, RUNS_VIEW

    req = urllib.request.Request(f"{base}/api/2.0/mlflow/experiments/search", method="POST",
                                 data=json.dumps({"max_results": 1000}).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        exps = json.load(r).get("experiments", [])
    out = {}
    for e in exps:
        artifact = any(t["key"] == "gne.kind" for t in e.get("tags", []))
        view = f"runs?{ML_VIEW}&viewStateShareKey={VIEW_KEY}" if artifact else RUNS_VIEW
        out[e["name"]] = f"{base}/#/experiments/{e['experiment_id']}/{view}"
    return out


def check(results: list[tuple[bool, str]], ok: bool, what: str) -> None:
    results.append((ok, what))
    print(f"{'ok  ' if ok else 'FAIL'} {what}", flush=True)


_CELL = re.compile(r"(?<!\\)\|")


def md_rows(md: str) -> dict[str, tuple[str, str]]:
    """Row label -> (MAR cell, MRCP cell) of every table in a committed artifact's Markdown.

    Args:
        md: the text of ``experiments/results/<stem>.md``.

    Returns:
        One entry per table row, the cells as printed (``2.408 ± 0.136``, ``inf (1/5 reached)``).
    """
    out: dict[str, tuple[str, str]] = {}
    cols: Optional[list[str]] = None
    for line in md.splitlines():
        if not line.startswith("|"):
            cols = None
            continue
        cells = [c.strip().replace("\\|", "|") for c in _CELL.split(line.strip()[1:-1])]
        if cols is None:
            cols = cells
        elif not set(line) <= set("|-"):
            row = dict(zip(cols, cells, strict=False))
            mar = next(v for k, v in row.items() if k.startswith("MAR"))
            mrcp = next(v for k, v in row.items() if k.startswith("MRCP"))
            out[row["agent"]] = (mar, mrcp)
    return out


def compare_rows(table: dict[str, tuple[str, str]], shown: dict[str, dict[str, str]]) -> list[str]:
    """What differs between an artifact's table and its summary runs as the UI shows them.

    Args:
        table: :func:`md_rows` of the committed ``.md``.
        shown: run name -> the UI's cells (``metrics.`mar``` …, ``tags.`gne.mar``` …, ``cut``).

    Returns:
        One line per missing row, differing cell, cut name or name shown twice; empty when
        the UI shows the table.
    """
    from gne.report.summary import short_name

    bad = []
    for label, (mar, mrcp) in table.items():
        name = short_name(label)
        cells = shown.get(name)
        if cells is None:
            bad.append(f"row {label!r} (run {name!r}) missing")
            continue
        if cells.get("tags.`gne.mar`") != mar or cells.get("tags.`gne.mrcp`") != mrcp:
            bad.append(f"{name}: MAR / MRCP {cells.get('tags.`gne.mar`')!r} / {cells.get('tags.`gne.mrcp`')!r}, "
                       f"the table {mar!r} / {mrcp!r}")
        value = cells.get("metrics.`mar`", "-")
        want = mar.split(" ")[0]
        try:
            got = f"{float(value):.3f}"
        except ValueError:
            got = "–"
        if got != want:
            bad.append(f"{name}: metric mar {value!r} is not the table's {want}")
        if cells.get("cut"):
            bad.append(f"{name}: its name is cut in the runs table")
    if len(shown) != len(table):
        bad.append(f"{len(shown)} run(s) shown, the table has {len(table)} row(s)")
    return bad


# every rendered row of the runs table: its name (whole or cut) and each cell by column id
_ROWS_JS = """(() => { const out = {};
  for (const r of document.querySelectorAll('[role=row][row-index]')) {
    const i = r.getAttribute('row-index'); const o = out[i] = out[i] || {};
    for (const c of r.querySelectorAll('[col-id]')) {
      const id = c.getAttribute('col-id');
      if (id === 'attributes.`Run Name`') { const a = c.querySelector('a') || c;
        o.name = a.innerText.trim();
        o.cut = [c, ...c.querySelectorAll('*')].some(e => e.innerText && e.innerText.trim() === o.name
                                                     && e.clientWidth > 0 && e.scrollWidth > e.clientWidth + 1); }
      else o[id] = c.innerText.trim(); } }
  return Object.values(out).filter(o => o.name); })()"""


def shown_rows(browser: Browser, n: int, seconds: float = 90) -> dict[str, dict[str, str]]:
    """The runs table's rows by run name, once ``n`` have their ``gne.mar`` cell."""
    end = time.monotonic() + seconds
    rows: list[dict] = []
    while time.monotonic() < end:
        rows = browser.eval(_ROWS_JS) or []
        if len(rows) >= n and all(r.get("tags.`gne.mar`") for r in rows):
            break
        time.sleep(1)
    return {r["name"]: r for r in rows}


def chart_view(browser: Browser, shot: Path, labels: list[str]) -> tuple[bool, str]:
    """Click the chart view (the second icon of the view switch) and wait for the learning
    curves: every row named in the chart view's run list, a ``mean_reward`` chart drawn."""
    from gne.report.summary import short_name

    browser.click("", css="[role=radiogroup] label:nth-of-type(2)")
    names = [short_name(lb) for lb in labels]
    end = time.monotonic() + 90
    text = ""
    while time.monotonic() < end:
        text = browser.eval("document.body.innerText") or ""
        if "mean_reward" in text and all(n in text for n in names):
            break
        time.sleep(1)
    end = time.monotonic() + 120  # the curves draw once every run's histories have arrived
    while time.monotonic() < end and not browser.eval(
            "document.querySelectorAll('.scatterlayer .trace').length > 0 && "
            "!document.querySelector('[class*=spinner], [data-testid*=spinner], .anticon-loading')"):
        time.sleep(1)
    time.sleep(3)
    browser.screenshot(shot)
    missing = [n for n in names if n not in text]
    cut = [r["name"] for r in browser.eval(_ROWS_JS) or [] if r.get("cut")]
    ok = "mean_reward" in text and not missing and not cut
    return ok, f"mean_reward charts; rows missing from the chart view: {missing or 'none'}; names cut: {cut or 'none'}"


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=int, default=None, help="the UI's port (default: a free one)")
    p.add_argument("--store", type=Path, default=None,
                   help="folder of the store (default: a fresh temporary one; a kept one is restored only once)")
    p.add_argument("--ui", default=None, help="check a UI already serving here (e.g. http://127.0.0.1:5000) instead")
    p.add_argument("--results", type=Path, default=ROOT / "experiments" / "results",
                   help="the committed tables to compare with (default experiments/results)")
    a = p.parse_args(argv)
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        print("skipped: no chromium on PATH (Debian: apt-get install -y chromium)")
        return SKIP
    try:
        import websockets.sync.client  # noqa: F401
    except ImportError:
        print("skipped: the websockets package is not installed (pip install websockets)")
        return SKIP
    RESULTS.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="gne-ui-"))
    store = a.store or tmp
    store.mkdir(parents=True, exist_ok=True)
    uri = f"sqlite:///{store.resolve() / 'mlflow.db'}"
    port = a.port or free_port()
    base = f"http://127.0.0.1:{port}"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    t0 = time.perf_counter()
    server = None if a.ui else subprocess.Popen(
        [sys.executable, "-m", "gne.report.ui", "--uri", uri, "--port", str(port)], cwd=ROOT, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    results: list[tuple[bool, str]] = []
    browser = None
    try:
        landing = None
        if server is None:
            base = a.ui.rstrip("/")
            urls = ui_urls(base)
        else:
            log = []
            assert server.stdout is not None
            for line in server.stdout:  # restore, summaries, the addresses, then "serving"
                log.append(line.rstrip())
                print(f"  | {line}", end="", flush=True)
                if line.startswith("serving"):
                    break
            urls = dict(ln.strip().split(": ", 1) for ln in log if ln.startswith("  ") and ": http" in ln)
            landing = next((ln.split(" ", 1)[1] for ln in log if ln.startswith("open ")), None)
        check(results, wait_http(f"{base}/health", 300), f"mlflow ui answers on {base} "
              f"({time.perf_counter() - t0:.0f} s after make ui started, restore included)")
        stems = sorted(p.name.removesuffix(".rows.json") for p in a.results.glob("*.rows.json"))
        check(results, all(f"gne/{s}" in urls for s in stems) and {"gne/acrobot", "gne/cartpole"} <= set(urls),
              f"an experiment per system and per artifact: {sorted(urls)}")
        browser = Browser(exe, tmp / "profile")
        browser.call("Page.enable")
        browser.call("Emulation.setDeviceMetricsOverride", width=1800, height=1300, deviceScaleFactor=1, mobile=False)
        landing = landing or urls.get("gne/table1", "")
        readme = (ROOT / "README.md").read_text(encoding="utf-8")
        check(results, landing.replace(base, "http://127.0.0.1:5000") in readme or a.ui is not None,
              f"the README gives the landing address make ui prints ({landing})")
        browser.open(landing)
        text = browser.wait_text("RSActor(n=100,L=10)", 180)  # a cold UI on a busy machine is slow
        browser.click("", css="[data-component-id='mlflow.assistant.chat_panel.close']")  # room for columns
        time.sleep(3)
        browser.screenshot(RESULTS / "ui_landing.png")
        check(results, "gne/table1" in text and "Run Name" in text and "Traces" in text
              and browser.eval("!!document.querySelector('[role=radiogroup] label')"),
              "the landing is Table 1's experiment in the model-training runs view")
        for stem in stems:
            table = md_rows((a.results / f"{stem}.md").read_text(encoding="utf-8"))
            browser.open(urls[f"gne/{stem}"])
            shown = shown_rows(browser, len(table))
            bad = compare_rows(table, shown)
            check(results, not bad, f"gne/{stem}: {len(table)} row(s) of {stem}.md, MAR / MRCP as the table "
                                    f"prints them" + (f": {'; '.join(bad)}" if bad else ""))
            if stem in ("table1", "table6"):
                ok, what = chart_view(browser, RESULTS / f"ui_{stem}_chart.png", list(table))
                check(results, ok, f"gne/{stem}: one click to the chart view: {what}")
    except Exception as err:  # noqa: BLE001 - a failed step is a failed check, then clean up
        check(results, False, f"{type(err).__name__}: {err}")
    finally:
        if browser is not None:
            browser.close()
        if server is not None:
            os.killpg(server.pid, signal.SIGTERM)  # the UI and its uvicorn workers, all of its session
            try:
                server.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
        shutil.rmtree(tmp, ignore_errors=True)
    failed = [w for ok, w in results if not ok]
    print(f"{len(results) - len(failed)} of {len(results)} checks hold ({time.perf_counter() - t0:.0f} s)"
          + (f"; failed: {failed}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
