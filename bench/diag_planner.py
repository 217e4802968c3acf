"""Does the planner help or hurt the guide it is given? One model and one guide, several actors.

    MUJOCO_GL=disable .venv/bin/python bench/diag_planner.py [--run RUN_ID] [--episodes 2]
        [--variants greedy ge ge_total ge_t0.1 ge_n100]

Loads the checkpoint (model p̂ and guide ξ after its last finished episode) of an unfinished
or finished run of ``<env> explorer=heating value=bootstrap`` (default: the newest Cartpole
SAC-G&E run in the store; ``--source mbpo``: of ``explorer=none``, MBPO's), and plays test
episodes on the real system with the same p̂ and ξ and nothing learned, under each variant:

* ``greedy``: MBPO(ξ), the guide's mean action;
* ``ge``: the run's own G&E actor (heating + bootstrap);
* ``ge_total``: heating, rollouts scored by their reward alone (no bootstrap);
* ``ge_t<x>``: heating with ``explorer.gauss_t_max = x`` (narrower temperatures);
* ``ge_n<k>``: heating + bootstrap with k rollouts instead of n.

Each variant plays the same start states (seeds 10 000 + i); it prints the mean reward per
episode, the median winning temperature and the ms per decision. If ``greedy`` beats ``ge``
with the same p̂ and ξ, the planner's choice among its rollouts (model error, the value at
s_L, the noise of the winning row) costs reward, whatever the guide's training.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace

import numpy as np
import torch
from common import stored_run

from gne.actors import make_actor
from gne.bricks import MODELS
from gne.config import compose
from gne.store import CHECKPOINT
from gne.systems import make_system
from gne.traces import rollout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="cartpole")
    ap.add_argument("--run", default=None, help="MLflow run id (default: the newest run of the --source config)")
    ap.add_argument("--source", choices=("ge", "mbpo"), default="ge",
                    help="whose p̂ and ξ: the G&E run's (explorer=heating value=bootstrap) or MBPO's (explorer=none)")
    ap.add_argument("--uri", default=None)
    ap.add_argument("--experiment", default="gne")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--T", type=int, default=None, help="steps per test episode (default: the budget's)")
    ap.add_argument("--variants", nargs="*", default=["greedy", "ge", "ge_total", "ge_t0.1"])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = compose(f"env={args.env}", "explorer=heating", "value=bootstrap", "seed=0")
    source = cfg if args.source == "ge" else compose(f"env={args.env}", "explorer=none", "seed=0")
    client, run = stored_run(source, args.run, args.uri, args.experiment)
    with tempfile.TemporaryDirectory() as tmp:
        state = torch.load(client.download_artifacts(run.info.run_id, CHECKPOINT, tmp), weights_only=False)
    T = args.T or cfg.budget.T
    system = make_system(cfg.env, T)
    model = MODELS.make(cfg.model, system)
    model.load_state_dict(state["model"])

    def actor(c):
        """The config's actor (gne.actors) holding the checkpoint's guide."""
        a = make_actor(c, system)
        a.load_state_dict(state["actor"])
        return a

    print(f"run {run.info.run_id} ({run.info.run_name}, {run.info.status}), checkpoint after "
          f"episode {state['episode']}; {args.episodes} test episodes of T={T} per variant")

    def planning(c):
        return actor(c).policy(model)

    def variant(name):
        if name == "greedy":  # MBPO's actor: the guide's μ(s)
            return actor(compose(f"env={args.env}", "explorer=none", "seed=0")).policy(model)
        if name == "ge":
            return planning(cfg)
        if name == "ge_total":
            return planning(compose(f"env={args.env}", "explorer=heating", "value=total"))
        if name.startswith("ge_t"):  # the same schedule shape, squeezed below t_max
            e, t_max = cfg.explorer, float(name[4:])
            shrink = (t_max - e.gauss_t_min) / (e.gauss_t_max - e.gauss_t_min)
            knee = e.gauss_t_min + (e.gauss_t_knee - e.gauss_t_min) * shrink
            return planning(replace(cfg, explorer=replace(e, gauss_t_max=t_max, gauss_t_knee=knee)))
        if name.startswith("ge_n"):
            return planning(replace(cfg, budget=replace(cfg.budget, n=int(name[4:]))))
        raise SystemExit(f"unknown variant {name!r}")

    print(f"{'variant':10s} {'MR per episode':30s} {'mean':>6s} {'winner T med':>12s} {'ms/dec':>7s}")
    for name in args.variants:
        policy = variant(name)
        mrs, temps, ms = [], [], []
        for i in range(args.episodes):
            torch.manual_seed(10_000 + i)
            t0 = time.perf_counter()
            tr = rollout(policy, system, T, seed=10_000 + i)
            ms.append(1e3 * (time.perf_counter() - t0) / T)
            mrs.append(tr.mean_reward)
            wp = (tr.info or {}).get("winner_param")
            if wp is not None:
                temps.append(float(np.median(wp)))
        med = f"{np.median(temps):.3f}" if temps else "-"
        print(f"{name:10s} {' '.join(f'{m:.3f}' for m in mrs):30s} {np.mean(mrs):6.3f} {med:>12s} "
              f"{np.mean(ms):7.1f}", flush=True)


if __name__ == "__main__":
    main()
