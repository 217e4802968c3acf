"""Before/after of the Cartpole decision's fast paths, in one run, with the same actions.

    MUJOCO_GL=disable .venv/bin/python bench/bench_decision_paths.py [--reps 6] [--decisions 20]

SAC(n=500,L=20)-Guide&Explore decisions on a briefly fitted DARMDN and SAC: "before" puts
back the general paths (DARMDN sampling through ``_sample_mixture``, heating reading
``guide.dist(obs).mean``), "after" is the code as it is; ``--decisions`` decisions each,
alternated ``--reps`` times, medians; it checks that both give the same action at every
decision.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

import gne.models.mdn as mdn  # noqa: E402
from gne.bricks import EXPLORERS, GUIDES, MODELS, VALUES  # noqa: E402
from gne.config import compose  # noqa: E402
from gne.explorers import Pi0  # noqa: E402
from gne.planning import trajopt  # noqa: E402
from gne.systems import make_system  # noqa: E402
from gne.traces import rollout  # noqa: E402


def general_sample(self, x, det):
    """DARMDN.sample before the fast path: every dimension through _sample_mixture."""
    ys: list[torch.Tensor] = []
    for j in range(self.D):
        ys.append(mdn._sample_mixture(*self._params_j(j, torch.cat([x, *ys], -1)), det=det))
    return torch.cat(ys, -1)


def general_heating(self, obs):
    """Continuous heating before the fast path: μ read from the guide's Normal."""
    mu = self.guide.dist(obs).mean
    std = self.temps.unsqueeze(-1) * self.half
    return torch.maximum(torch.minimum(mu + std * torch.randn_like(mu), self.high), self.low)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=6)
    ap.add_argument("--decisions", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    ge = compose("env=cartpole", "explorer=heating", "value=bootstrap")
    system = make_system(ge.env, 1000)
    traces = [rollout(Pi0(system.env.action_space).on_system(s), system, 1000, seed=s) for s in range(2)]
    model = MODELS.make(ge.model, system)
    model.fit(traces)
    guide = GUIDES.make(replace(ge.guide, steps_per_episode=2000, learning_starts=500), system, seed=0)
    guide.learn(model, traces)
    states = torch.as_tensor(np.concatenate([t.obs for t in traces]))
    heating = EXPLORERS.make(ge.explorer, system.env.action_space, 500, guide)
    boot = VALUES.make(ge.value, guide=guide)
    paths = {"before": (general_sample, general_heating),
             "after": (mdn.DARMDN.sample, type(heating).__call__)}

    def decide(k):
        torch.manual_seed(k)
        return trajopt(states[k], model.step, system.reward, heating, 500, 20, boot)

    ms: dict[str, list[float]] = {name: [] for name in paths}
    actions: dict[str, list[torch.Tensor]] = {}
    for _ in range(args.reps):
        for name, (sample, call) in paths.items():
            mdn.DARMDN.sample, type(heating).__call__ = sample, call
            decide(0)
            t0 = time.perf_counter()
            out = [decide(k) for k in range(args.decisions)]
            ms[name].append(1e3 * (time.perf_counter() - t0) / args.decisions)
            actions.setdefault(name, [o.action for o in out])
    mdn.DARMDN.sample, type(heating).__call__ = paths["after"]
    same = all(torch.equal(a, b) for a, b in zip(actions["before"], actions["after"], strict=True))
    before, after = float(np.median(ms["before"])), float(np.median(ms["after"]))
    print(f"SAC(n=500,L=20)-Guide&Explore, cartpole, ms/decision: before {before:.1f}  after {after:.1f}  "
          f"ratio {before / after:.2f}x; same actions: {same}")


if __name__ == "__main__":
    main()
