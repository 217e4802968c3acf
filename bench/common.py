"""What the bench scripts share, so that each measures the package's own pieces.

A script runs as ``.venv/bin/python bench/<name>.py``: Python puts ``bench/`` first on the
import path, so ``import common`` finds this file, and ``gne`` is the installed (editable)
package. Configs come from :func:`gne.config.compose` (what ``python -m gne.run
<overrides>`` would run, ``defaults`` composed and validated); stored runs are found by
:func:`gne.store.find_runs`, as ``gne.run`` finds them.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Optional

# before gne imports dm_control (Cartpole), which reads it once: no rendering here
os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from mlflow import MlflowClient  # noqa: E402
from mlflow.entities import Run  # noqa: E402

from gne.bricks import GUIDES, MODELS  # noqa: E402
from gne.config import Config, config_hash  # noqa: E402
from gne.explorers import Pi0  # noqa: E402
from gne.store import find_runs, resolve_uri  # noqa: E402
from gne.systems import System  # noqa: E402
from gne.traces import Trace, rollout  # noqa: E402


def machine() -> str:
    """This host's cores and load averages, for a bench's header: where other jobs share the
    machine, wall times measure them too, the CPU times of this process do not.

    Returns:
        e.g. "16 cores, load average 1.2 / 0.9 / 0.8".
    """
    load = os.getloadavg()
    return f"{os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}"


def random_traces(system: System, T: int, episodes: int) -> list[Trace]:
    """Episodes of π0 on the real system, as a run's episode 0 is played.

    Args:
        system: the real system.
        T: steps per episode.
        episodes: how many; episode k is seeded k.

    Returns:
        The traces, in seed order.
    """
    return [rollout(Pi0(system.env.action_space).on_system(s), system, T, seed=s) for s in range(episodes)]


def guide_and_explore(*overrides: str, episodes: int = 2):
    """A G&E+bootstrap config of ``overrides``, its model and guide fitted on ``episodes``
    random episodes (:func:`fitted`), the states of those episodes and the bootstrap score.

    Returns:
        (config, system, model, guide, states [E·(T+1), d_s], score).
    """
    from gne.bricks import VALUES
    from gne.config import compose
    from gne.systems import make_system

    torch.manual_seed(0)
    ge = compose(*overrides, "explorer=heating", "value=bootstrap")
    system = make_system(ge.env, ge.budget.T)
    traces = random_traces(system, ge.budget.T, episodes)
    model, guide = fitted(ge, system, traces)
    states = torch.as_tensor(np.concatenate([t.obs for t in traces]))
    return ge, system, model, guide, states, VALUES.make(ge.value, guide=guide)


def alternation_parser(doc: str, envs, reps: int) -> argparse.ArgumentParser:
    """The command line of a bench that alternates two variants in chunks of decisions."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--env", default="both", choices=[*envs, "both"])
    ap.add_argument("--reps", type=int, default=reps)
    ap.add_argument("--decisions", type=int, default=50)
    return ap


def alternation_main(doc: str, envs, bench: Callable[[str, int, int], None], header: str,
                     reps: int = 6) -> None:
    """Parse :func:`alternation_parser`'s line, set one torch thread, print ``header``
    (``str.format``-ed with ``args``) and run ``bench(env, reps, decisions)`` per env."""
    args = alternation_parser(doc, envs, reps=reps).parse_args()
    torch.set_num_threads(1)
    print(header.format(args=args, torch=torch))
    for env in (envs if args.env == "both" else (args.env,)):
        bench(env, args.reps, args.decisions)


def compared(cpu: dict[str, list[float]], wall: dict[str, list[float]], a: str, b: str) -> str:
    """"CPU a x b y ratio r; wall ..." of two variants' chunk times (medians, ms)."""
    out = []
    for what, t in (("CPU", cpu), ("wall", wall)):
        x, y = float(np.median(t[a])), float(np.median(t[b]))
        out.append(f"{what} {a} {x:.2f} {b} {y:.2f} ratio {x / y:.2f}x")
    return "; ".join(out)


def fitted(cfg: Config, system: System, traces: list[Trace], device: torch.device | str = "cpu",
           guide_steps: int = 2000):
    """The config's model fitted on ``traces`` and its guide trained briefly on that model:
    decision time depends on the guide's size, not on how well it plays.

    Args:
        cfg: a composed config (its ``model`` and ``guide`` are built).
        system: the system both are built for.
        traces: the model's data, and the guide's real transitions.
        device: where model and guide live.
        guide_steps: model steps of the guide's one ``learn`` (learning from step 500).

    Returns:
        (model, guide).
    """
    model = MODELS.make(cfg.model, system, device=device)
    model.fit(traces)
    gcfg = replace(cfg.guide, steps_per_episode=guide_steps, learning_starts=500)
    guide = GUIDES.make(gcfg, system, seed=0, device=device)
    guide.learn(model, traces)
    return model, guide


def median_s(fn: Callable[[], object], reps: int, warm_up: bool = True,
             device: torch.device | str = "cpu") -> tuple[float, float]:
    """Median wall and CPU seconds of ``fn()``. On a shared machine the CPU time of this
    process is the load-independent cost.

    Args:
        fn: the call timed.
        reps: timed calls.
        warm_up: one untimed call first (caches, lazy imports, CUDA kernels).
        device: on CUDA each call is synchronised before its clocks stop.

    Returns:
        (wall seconds, CPU seconds), medians over the ``reps`` calls.
    """
    cuda = torch.device(device).type == "cuda"
    if warm_up:
        fn()
    wall, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        if cuda:
            torch.cuda.synchronize()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def stored_run(cfg: Config, run_id: Optional[str] = None, uri: Optional[str] = None,
               experiment: str = "gne") -> tuple[MlflowClient, Run]:
    """A run of the store: ``run_id``, or else the newest run of ``cfg`` (same config hash,
    seed included), whatever its status.

    Args:
        cfg: the config whose runs are looked up when ``run_id`` is None.
        run_id: an MLflow run id, taken as it is.
        uri: the store (None: the project's default, as ``tracking.uri``).
        experiment: the MLflow experiment.

    Returns:
        (a client of the store, the run).
    """
    uri = resolve_uri(uri)
    client = MlflowClient(tracking_uri=uri)
    if run_id:
        return client, client.get_run(run_id)
    chash = config_hash(cfg)
    runs = find_runs(uri, experiment, chash)
    if not runs:
        raise SystemExit(f"no run with config hash {chash} in experiment {experiment!r} of {uri}")
    return client, runs[0]


class Lines:
    """Printed lines, kept so that a script's ``--out`` gets the same text."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, line: str = "") -> None:
        """Print ``line`` now and keep it."""
        print(line, flush=True)
        self.lines.append(line)

    def write(self, path: Optional[str]) -> None:
        """Write the lines so far to ``path`` (None: nowhere)."""
        if path:
            Path(path).write_text("\n".join(self.lines) + "\n")
