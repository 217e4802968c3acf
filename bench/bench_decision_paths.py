"""Before/after of the G&E decision's fast paths, in one run, with the same numbers.

    MUJOCO_GL=disable .venv/bin/python bench/bench_decision_paths.py [--env acrobot|cartpole|both]
        [--reps 6] [--decisions 50]

Guide&Explore + bootstrap decisions at the paper's budgets on a briefly fitted model and
guide: DQN(n=100,L=10) on a DMDN for Acrobot, SAC(n=500,L=20) on a DARMDN for Cartpole.
"before" puts back the general paths, "after" is the code as it is:

- acrobot: DMDN sampling through ``_sample_mixture`` (σ clamp, reshapes), the guide's
  Q-values through SB3's ``QNetwork.forward``, heating reading ``guide.dist(obs).logits``
  (a Categorical built and checked every rollout step) and drawing with
  ``torch.multinomial`` (its validity checks every call);
- cartpole: DARMDN sampling through ``_sample_mixture`` for every dimension and heating
  reading ``guide.dist(obs).mean``.

``--decisions`` decisions each, the two alternated ``--reps`` times (the machine may be
shared: each chunk is timed in this process's CPU time and in wall time, medians of the
chunks); it checks that both give the same action and the same rollout scores, bit for bit,
at every decision.
"""
from __future__ import annotations

import time

import torch
from common import alternation_main, compared, guide_and_explore

import gne.models.mdn as mdn
from gne.bricks import EXPLORERS
from gne.explorers.heating import HeatingExplorer, heated_probs
from gne.guides.dqn import DQNGuide
from gne.models.mixture import _sample_mixture
from gne.planning import trajopt


def general_darmdn_sample(self, x, det):
    """DARMDN.sample before the fast path: every dimension through _sample_mixture."""
    ys: list[torch.Tensor] = []
    for j in range(self.D):
        ys.append(_sample_mixture(*self._params_j(j, torch.cat([x, *ys], -1)), det=det))
    return torch.cat(ys, -1)


def general_dmdn_sample(self, x, det):
    """DMDN.sample before the fast path: the full mixture parameters, then _sample_mixture."""
    return _sample_mixture(*self.params(x), det=det)


def general_heating(self, obs):
    """Continuous heating before the fast path: μ read from the guide's Normal."""
    mu = self.guide.dist(obs).mean
    std = self.temps.unsqueeze(-1) * self.half
    return torch.maximum(torch.minimum(mu + std * torch.randn_like(mu), self.high), self.low)


def general_discrete_heating(self, obs):
    """Discrete heating before the fast paths: the logits of a Categorical built every step,
    drawn by torch.multinomial (with its per-call checks)."""
    return torch.multinomial(heated_probs(self.guide.dist(obs).logits, self.temps), 1).squeeze(-1)


def general_q_values(self, obs):
    """DQN Q-values before the fast path: SB3's QNetwork.forward (preprocess, extractor)."""
    return self.agent.q_net(obs)


# env -> (overrides, n, L, {(owner, attribute): the general path it replaces})
CASES = {
    "acrobot": (("env=acrobot",), 100, 10, {
        (mdn.DMDN, "sample"): general_dmdn_sample,
        (HeatingExplorer, "__call__"): general_discrete_heating,
        (DQNGuide, "q_values"): general_q_values}),
    "cartpole": (("env=cartpole",), 500, 20, {
        (mdn.DARMDN, "sample"): general_darmdn_sample,
        (HeatingExplorer, "__call__"): general_heating}),
}


def bench(env: str, reps: int, decisions: int) -> None:
    overrides, n, L, general = CASES[env]
    ge, system, model, guide, states, boot = guide_and_explore(*overrides)
    heating = EXPLORERS.make(ge.explorer, system.env.action_space, n, guide)
    paths = {"before": general, "after": {key: getattr(*key) for key in general}}

    def decide(k):
        torch.manual_seed(k)
        return trajopt(states[k], model.step, system.reward, heating, n, L, boot)

    cpu: dict[str, list[float]] = {name: [] for name in paths}
    wall: dict[str, list[float]] = {name: [] for name in paths}
    shots: dict[str, list] = {}
    for _ in range(reps):
        for name, patch in paths.items():
            for (owner, attr), fn in patch.items():
                setattr(owner, attr, fn)
            decide(0)
            c0, t0 = time.process_time(), time.perf_counter()
            out = [decide(k) for k in range(decisions)]
            cpu[name].append(1e3 * (time.process_time() - c0) / decisions)
            wall[name].append(1e3 * (time.perf_counter() - t0) / decisions)
            shots.setdefault(name, out)
    for (owner, attr), fn in paths["after"].items():
        setattr(owner, attr, fn)
    same = all(torch.equal(a.action, b.action) and torch.equal(a.values, b.values)
               for a, b in zip(shots["before"], shots["after"], strict=True))
    print(f"{guide.NAME}(n={n},L={L})-Guide&Explore+bootstrap, {env}, ms/decision: "
          f"{compared(cpu, wall, 'before', 'after')}; same actions and scores: {same}")


def main() -> None:
    alternation_main(__doc__, CASES, bench, "torch threads=1; {args.decisions} decisions a chunk, "
                     "{args.reps} chunks each, alternated")


if __name__ == "__main__":
    main()
