"""``python -m gne.run [overrides]``: one ITERATEDMBRL run per (config, seed), tracked in MLflow.

``-m seed=0-4`` sweeps seeds 0..4 (rewritten to Hydra's ``range(0,5)``; ``seed=range(5)``
and ``seed=0,1,2`` work as usual). A FINISHED run with the same config and seed is reused;
an interrupted one resumes from its last finished episode.
"""
from __future__ import annotations

import logging
import re
import signal
import sys
import time
from typing import Optional

import hydra
import mlflow
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from gne import metrics
from gne.actors import make_actor
from gne.config import Config, register, validate
from gne.models import Model
from gne.systems import make_system
from gne.tracking import Recorder, mean_rewards
from gne.loop import iterated_mbrl

log = logging.getLogger("gne")
register()

_SEED_RANGE = re.compile(r"^(?P<key>[+~]{0,2}seed)=(?P<a>\d+)-(?P<b>\d+)$")


def expand_seed_ranges(argv: list[str]) -> list[str]:
    """Rewrite ``seed=A-B`` (inclusive) to Hydra's ``seed=range(A,B+1)``."""
    out = []
    for arg in argv:
        m = _SEED_RANGE.match(arg)
        if m:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise SystemExit(f"error: seed range {a}-{b} is empty (write low-high)")
            arg = f"{m['key']}=range({a},{b + 1})"
        out.append(arg)
    return out


def _sweep() -> str:
    """The Hydra sweep folder of a multirun job (tag ``gne.sweep``), else "single"."""
    try:
        hc = HydraConfig.get()
    except ValueError:  # not under Hydra (tests call run() directly)
        return "single"
    return str(hc.sweep.dir) if hc.mode.name == "MULTIRUN" else "single"


def _stop(signum, frame):
    raise KeyboardInterrupt(f"stopped by signal {signum}")


def run(cfg: DictConfig) -> float:
    """Validate, then run (or reuse, or resume) one seed; returns its MAR."""
    c: Config = validate(cfg)
    try:  # a `kill` marks the run KILLED (resumable) instead of leaving it RUNNING
        signal.signal(signal.SIGTERM, _stop)
    except ValueError:  # not the main thread
        pass
    torch.set_num_threads(c.threads)  # joblib reuses workers: set it every job
    if mlflow.active_run() is not None:  # likewise a stale active run from a previous job
        mlflow.end_run()
    system = make_system(c.env, c.budget.T)
    n_actions = system.n_actions if system.discrete else None
    model = Model(c.model, system.obs_dim, system.act_dim, n_actions)
    actor = make_actor(c, system)
    rec = Recorder(c, actor.name, OmegaConf.to_yaml(OmegaConf.structured(c)), sweep=_sweep())
    tag = f"[{c.env.name} {actor.name} seed={c.seed}]"

    finished, resumable = rec.previous()
    if finished is not None and not c.tracking.rerun:
        mr = mean_rewards(rec.client, finished.info.run_id)
        log.info("%s reusing FINISHED run %s (tracking.rerun=true to run again)", tag, finished.info.run_id)
        return metrics.mar(mr)

    traces = None
    if resumable is not None:
        state, traces = rec.load(resumable)
        model.load_state_dict(state["model"])
        actor.load_state_dict(state["actor"])
        log.info("%s resuming run %s after episode %d", tag, resumable.info.run_id, state["episode"])
    rec.start(resume=resumable)
    log.info("%s MLflow run %s in %s", tag, rec.run_id, rec.uri)
    b = c.budget
    clock = [time.perf_counter()]

    def on_episode(tau, trace, report):
        now = time.perf_counter()
        m = {"mean_reward": trace.mean_reward, "episode_seconds": now - clock[0],
             "decision_ms": 1e3 * trace.decision_time / trace.T}
        if report is not None:
            m.update(fit_seconds=report.seconds, fit_epochs=report.epochs, valid_nll=report.valid_nll)
        if getattr(actor, "guide", None) is not None:
            m["guide_seconds"] = actor.guide.train_seconds
        if "winner_param" in trace.info:
            m["winner_param_median"] = float(np.median(trace.info["winner_param"]))
        state = None if c.guide.kind == "dqn_real" else {"model": model.state_dict(), "actor": actor.state_dict()}
        rec.episode(tau, trace, m, state)
        clock[0] = time.perf_counter()
        if c.progress:
            fit = f" fit {report.seconds:.1f}s/{report.epochs}ep" if report else ""
            if "guide_seconds" in m and report:
                fit += f" guide {m['guide_seconds']:.1f}s"
            log.info("%s episode %d/%d mean reward %.3f%s decide %.2f ms/step  %.1fs",
                     tag, tau, b.N, trace.mean_reward, fit, m["decision_ms"], m["episode_seconds"])

    if c.guide.kind == "dqn_real":  # the model-free baseline: DQN on the real system
        return _model_free(c, system, rec, on_episode)
    try:
        traces = iterated_mbrl(system, model, actor, b.N, b.T, c.seed, traces=traces,
                               on_episode=on_episode, first=c.model.first, last=c.model.last)
    except BaseException:
        rec.end("KILLED" if sys.exc_info()[0] is KeyboardInterrupt else "FAILED")
        raise
    return _finish(c, rec, [tr.mean_reward for tr in traces])


def _model_free(c: Config, system, rec: Recorder, on_episode) -> float:
    """guide=dqn_real: N + 1 episodes of SB3 DQN on the real system (no resume: rerun)."""
    from gne.guides.model_free import train_on_real

    mr: list[float] = []

    def record(tau, trace):
        mr.append(trace.mean_reward)
        on_episode(tau, trace, None)

    try:
        train_on_real(c.guide, system, c.budget.T, c.budget.N + 1, c.seed, record)
    except BaseException:
        rec.end("KILLED" if sys.exc_info()[0] is KeyboardInterrupt else "FAILED")
        raise
    return _finish(c, rec, mr)


def _finish(c: Config, rec: Recorder, mr: list[float]) -> float:
    summary = {"mar": metrics.mar(mr), "mrcp": metrics.mrcp(mr, c.env.rbar, c.budget.T)}
    rec.summary({k: v for k, v in summary.items() if np.isfinite(v)})
    rec.end("FINISHED")
    log.info("[%s %s seed=%d] done: MAR %.3f MRCP(%g) %s", c.env.name, rec.agent, c.seed,
             summary["mar"], c.env.rbar, summary["mrcp"])
    return summary["mar"]


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    return run(cfg)


def normalize_argv(argv: list[str]) -> list[str]:
    """Expand seed ranges and put ``-m``/``--multirun`` first: argparse refuses overrides
    after the flag once the positional overrides were consumed (``a=1 -m seed=0-4``)."""
    args = expand_seed_ranges(argv[1:])
    flags = [a for a in args if a in ("-m", "--multirun")]
    return [argv[0], *flags, *[a for a in args if a not in ("-m", "--multirun")]]


def main() -> None:
    sys.argv = normalize_argv(sys.argv)
    _hydra_main()


if __name__ == "__main__":
    main()
