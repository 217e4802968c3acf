"""The MLflow UI as a newcomer meets it, checked in a real browser (headless Chromium).

What ``make ui`` does on a fresh clone, in a fresh store (a temporary sqlite file, so the
project's own store is untouched): restore the committed run archive, serve ``mlflow ui``
on 127.0.0.1, then open each system's runs table in Debian's ``chromium`` (driven over the
DevTools protocol) and check what it shows: one experiment per system holding that
system's runs alone, the runs named by ``gne.label`` (model-free DQN, the multi-ε agent,
Table 6's weak guide told apart from Table 1's), the ``mar`` / ``mrcp`` columns, and the
chart view's ``mean_reward``. Screenshots go to ``bench/results/ui_*.png``.

    .venv/bin/python bench/ui_check.py [--port 5077] [--store DIR]

Exits 0 when every check holds, 1 when one fails, 2 (skipped) without ``chromium``
(``apt-get install -y chromium``) or the ``websockets`` package.
"""
from __future__ import annotations

import argparse
import base64
import json
import os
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
    """Experiment name -> its runs table, as ``make ui`` prints them, from a serving UI."""
    from gne.report.ui import RUNS_VIEW

    req = urllib.request.Request(f"{base}/api/2.0/mlflow/experiments/search", method="POST",
                                 data=json.dumps({"max_results": 1000}).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        exps = json.load(r).get("experiments", [])
    return {e["name"]: f"{base}/#/experiments/{e['experiment_id']}/{RUNS_VIEW}"
            for e in exps if e["name"] != "Default"}


def check(results: list[tuple[bool, str]], ok: bool, what: str) -> None:
    results.append((ok, what))
    print(f"{'ok  ' if ok else 'FAIL'} {what}", flush=True)


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=int, default=None, help="the UI's port (default: a free one)")
    p.add_argument("--store", type=Path, default=None, help="folder of the fresh store (default: a temporary one)")
    p.add_argument("--ui", default=None, help="check a UI already serving here (e.g. http://127.0.0.1:5000) instead")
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
        if server is None:
            base = a.ui.rstrip("/")
            urls = ui_urls(base)
        else:
            log = []
            assert server.stdout is not None
            for line in server.stdout:  # restore, then the addresses, then "serving"
                log.append(line.rstrip())
                print(f"  | {line}", end="", flush=True)
                if line.startswith("serving"):
                    break
            urls = dict(ln.strip().split(": ", 1) for ln in log if ln.startswith("  ") and ": http" in ln)
        check(results, set(urls) == {"gne/acrobot", "gne/cartpole"},
              f"one experiment per system: {sorted(urls)}")
        check(results, wait_http(f"{base}/health", 300), f"mlflow ui answers on {base} "
              f"({time.perf_counter() - t0:.0f} s after make ui started, restore included)")
        browser = Browser(exe, tmp / "profile")
        browser.call("Page.enable")
        # the README's address: the first experiment's runs table
        browser.open(f"{base}/#/experiments/1/runs")
        text = browser.wait_text("RSActor(n=100,L=10)", 180)  # a cold UI on a busy machine is slow
        check(results, "No Experiment" not in text and "gne/acrobot" in text,
              f"the README's URL #/experiments/1/runs opens gne/acrobot (page: {text[:300]!r})")
        browser.open(urls["gne/acrobot"])
        text = browser.wait_text("model-free DQN")
        time.sleep(3)  # let the table settle before the picture
        text = browser.eval("document.body.innerText") or ""
        shot = browser.screenshot(RESULTS / "ui_acrobot_runs.png")
        for name in ("model-free DQN [guide=dqn_paper budget.N=249]-seed0",
                     "DQN(n=100,L=10)-EpsGreedyExplore(ε per rollout) [guide=dqn_weak]-seed",
                     "MBPO(DQN) [guide=dqn_weak]-seed", "MBPO(DQN)-seed0", "RSActor(n=100,L=10)-seed"):
            check(results, name in text, f"acrobot runs table shows a run named {name!r}")
        check(results, "cartpole" not in text.lower() and "SAC" not in text, "no Cartpole run in gne/acrobot")
        # the README's clicks: Columns → mar, mrcp; Group by → gne.label; the chart view
        browser.click("", css="[data-component-id='mlflow.assistant.chat_panel.close']")  # room for columns
        panel = "[data-component-id='mlflow.experiment_page.runs_table.column_selector'] .du-bois-light-tree-title"
        for metric in ("mar", "mrcp"):
            if metric not in browser.headers():
                browser.click("Columns", "button")
                browser.click(metric, panel)
                browser.escape()
        headers = browser.headers()
        check(results, {"mar", "mrcp"} <= set(headers), f"Columns → mar, mrcp shows them (headers: {headers})")
        browser.click("Group by", "button")
        browser.click("gne.label", "[role=menuitemcheckbox]")
        browser.escape()
        time.sleep(3)
        text = browser.eval("document.body.innerText") or ""
        shot = browser.screenshot(RESULTS / "ui_acrobot_runs.png")
        groups = [ln.removeprefix("Group: ") for ln in text.splitlines() if ln.startswith("Group: ")]
        check(results, len(groups) >= 10 and {"MBPO(DQN)", "MBPO(DQN) [guide=dqn_weak]"} <= set(groups),
              f"Group by → gne.label: {len(groups)} groups, Table 1's MBPO(DQN) apart from Table 6's "
              f"weak guide ({groups})")
        print(f"screenshot {shot}")
        browser.open(urls["gne/cartpole"])
        text = browser.wait_text("model-free SAC")
        check(results, "model-free SAC [guide=sac_paper budget.N=149]-seed0" in text
              and "acrobot" not in text.lower() and "DQN" not in text, "gne/cartpole holds Cartpole's runs alone")
        browser.screenshot(RESULTS / "ui_cartpole_runs.png")
        browser.open(urls["gne/acrobot"].split("?")[0] + "?compareRunsMode=CHART")  # grouped still
        text = browser.wait_text("mean_reward")
        check(results, "mean_reward" in text and "mar" in text and "mrcp" in text,
              "the chart view has charts of mean_reward (per episode), mar and mrcp")
        # the learning curves alone: type mean_reward into "Search metric charts"
        if browser.click("", css="input[placeholder='Search metric charts']"):
            browser.call("Input.insertText", text="mean_reward")
        time.sleep(20)  # the curves draw once every group's histories have arrived
        print(f"screenshot {browser.screenshot(RESULTS / 'ui_acrobot_charts.png')}")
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
        if a.store is None:
            shutil.rmtree(tmp, ignore_errors=True)
    failed = [w for ok, w in results if not ok]
    print(f"{len(results) - len(failed)} of {len(results)} checks hold" + (f"; failed: {failed}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
