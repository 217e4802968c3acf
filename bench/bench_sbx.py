"""SBX (SB3's API on JAX) against SB3 and gne's Lean agents, at the guides' own settings.

    nice -n 10 .venv/bin/python bench/bench_sbx.py [--rounds 3] [--dqn-chunk 1500] [--sac-chunk 400]
    nice -n 10 .venv/bin/python bench/bench_sbx.py --only dqn --dqn-set guide.train_freq=16 guide.gradient_steps=16
    nice -n 10 .venv/bin/python bench/bench_sbx.py --only --resume-check

Needs the ``sbx`` extra (``pip install -e '.[sbx]'``: sbx-rl and jax, torch and SB3 left as
they are). Two guides, each at its config's knobs: DQN at conf/guide/dqn.yaml (Acrobot) and
SAC at conf/guide/sac.yaml (Cartpole). For each, three agents: SB3's own class, gne's Lean
class built by the guide's own ``sb3()`` (LeanDQN / LeanSAC, what the guide trains, at the
config's ``fused_adam``) and SBX's class with the same knobs (SBX has no gradient clipping in
DQN and updates SAC's target every gradient step: it has no ``target_update_interval``).
Each agent gets its own ``ModelVecEnv`` of one model, the guide's env (conf/model's model
fitted on 5 random episodes, capped at ``--fit-steps`` gradient steps: only the forward's
cost matters here; the guide's ``n_envs`` and ``horizon``).

Order: each buffer is filled by ``learn`` to just below ``learning_starts`` (the same
contents size for all, no update yet); the first ``train()`` call and the first ``learn()``
past the fill are timed alone (JAX traces and compiles the update there, then the policy's
forward); then ``--rounds`` rounds, agents alternating within each: ``train()`` alone
(``--*-chunk`` gradient steps in calls of the guide's ``gradient_steps``), then ``learn()``
for the same number of gradient steps (env steps and updates as the guide runs them). One
thread: ``torch.set_num_threads(1)``, XLA's CPU client single-threaded (XLA_FLAGS, set here
before jax is imported). Times are this process's CPU seconds (``time.process_time``, all
its threads: JAX's included) and wall seconds; medians over the rounds. ``--dqn-set`` and
``--sac-set`` override the guide config (the second line: the DQN guide's gradient steps
grouped 16 to a call, the same 16 model transitions per gradient step). ``--resume-check``
adds SBX's determinism and save/load checks (``resume_check``); ``--only`` with no guide
times none.
"""
from __future__ import annotations

import os

# before jax is imported: XLA's CPU backend on one thread, no accelerator probing
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import stable_baselines3 as sb3  # noqa: E402
import torch  # noqa: E402
from common import Lines, machine, random_traces  # noqa: E402

from gne.bricks import GUIDES, MODELS  # noqa: E402
from gne.config import compose  # noqa: E402
from gne.guides.dqn import dqn_knobs  # noqa: E402
from gne.guides.sac import sac_knobs  # noqa: E402
from gne.systems import make_system  # noqa: E402

try:
    import jax
    import sbx
except ImportError as exc:  # the extra is optional
    raise SystemExit(f"bench_sbx needs the sbx extra (pip install -e '.[sbx]'): {exc}") from exc

GUIDES_RUN = {"dqn": ("env=acrobot", "guide=dqn"), "sac": ("env=cartpole", "guide=sac")}
NAMES = ("SB3", "Lean", "SBX")


def knobs(kind: str, c: Any) -> dict:
    """The SB3 constructor arguments of the guide's ``sb3()`` builder (gne/guides), shared by
    SB3's and SBX's classes; SBX's SAC has no ``target_update_interval`` (given to SB3's alone)."""
    if kind == "dqn":
        return dqn_knobs(c, seed=0)
    kw = sac_knobs(c, seed=0)
    del kw["target_update_interval"]
    return kw


def agents(kind: str, fit_steps: int, overrides: list[str]) -> tuple[dict, Any, str]:
    """The three agents of one guide, each on its own model env (seed 0).

    Args:
        kind: "dqn" or "sac".
        fit_steps: the model fit's gradient-step cap.
        overrides: more config overrides (e.g. ``guide.gradient_steps=16``).

    Returns:
        ({name: agent}, the guide config, a one-line description).
    """
    cfg = compose(*GUIDES_RUN[kind], f"model.max_steps={fit_steps}", *overrides)
    system = make_system(cfg.env, cfg.budget.T)
    traces = random_traces(system, cfg.budget.T, 5)
    model = MODELS.make(cfg.model, system)
    model.fit(traces)
    guide = GUIDES.make(cfg.guide, system, seed=0)
    c = cfg.guide
    kw = knobs(kind, c)
    env = lambda: guide._env(model, traces, seed=0)  # noqa: E731
    if kind == "dqn":
        built = {"SB3": sb3.DQN("MlpPolicy", env(), device="cpu", **kw),
                 "Lean": guide.sb3(c, env(), seed=0),
                 "SBX": sbx.DQN("MlpPolicy", env(), **kw)}
    else:
        built = {"SB3": sb3.SAC("MlpPolicy", env(), device="cpu",
                                target_update_interval=c.target_update_interval, **kw),
                 "Lean": guide.sb3(c, env(), seed=0),
                 "SBX": sbx.SAC("MlpPolicy", env(), **kw)}
    what = (f"{cfg.env.name}, {GUIDES_RUN[kind][1]}: MLP{tuple(c.net_arch)}, batch {c.batch_size}, "
            f"{c.gradient_steps} gradient step(s) per {c.train_freq} VecEnv step(s) of {c.n_envs} "
            f"model envs, buffer {c.buffer_size}, learning_starts {c.learning_starts}, "
            f"Lean fused_adam={c.fused_adam}" + "".join(f", {o}" for o in overrides))
    return built, c, what


def clocks() -> tuple[float, float]:
    return time.process_time(), time.perf_counter()


def since(t: tuple[float, float]) -> tuple[float, float]:
    """(CPU s, wall s) since ``t``."""
    return time.process_time() - t[0], time.perf_counter() - t[1]


def train_calls(agent, calls: int, c) -> None:
    for _ in range(calls):  # keywords: SBX's DQN.train takes (batch_size, gradient_steps)
        agent.train(gradient_steps=c.gradient_steps, batch_size=c.batch_size)


def learn_cycles(agent, cycles: int, c) -> int:
    """``cycles`` collect-and-train cycles of ``learn`` (``train_freq`` VecEnv steps, then
    ``gradient_steps`` updates); returns the gradient steps taken."""
    n0 = agent._n_updates
    agent.learn(cycles * c.train_freq * c.n_envs, reset_num_timesteps=False)
    return agent._n_updates - n0


def bench(kind: str, rounds: int, chunk: int, fit_steps: int, overrides: list[str], out: Lines) -> dict:
    """Warm-up and interleaved rounds of one guide's three agents; prints and returns the
    medians {name: {metric: value}}."""
    built, c, what = agents(kind, fit_steps, overrides)
    out(f"\n## {kind.upper()}: {what}")
    calls = max(chunk // c.gradient_steps, 1)
    per_cycle = c.train_freq * c.n_envs  # env transitions per train() call
    fill = (c.learning_starts // per_cycle) * per_cycle  # no update yet: SB3 trains past it
    first: dict[str, dict[str, float]] = {}
    for name, agent in built.items():
        t = clocks()
        agent.learn(fill)
        fill_cpu = since(t)[0]
        t = clocks()
        train_calls(agent, 1, c)
        tr = since(t)
        t = clocks()
        learn_cycles(agent, 5, c)
        le = since(t)
        first[name] = {"fill": fill_cpu, "train_cpu": tr[0], "train_wall": tr[1],
                       "learn_cpu": le[0], "learn_wall": le[1]}
    rates: dict[str, dict[str, list[float]]] = {n: {} for n in built}
    for _ in range(rounds):
        for name, agent in built.items():
            t = clocks()
            train_calls(agent, calls, c)
            cpu, wall = since(t)
            n = calls * c.gradient_steps
            for key, v in (("train/cpu", n / cpu), ("train/wall", n / wall), ("train/par", cpu / wall)):
                rates[name].setdefault(key, []).append(v)
            t = clocks()
            n = learn_cycles(agent, calls, c)
            cpu, wall = since(t)
            for key, v in (("learn/cpu", n / cpu), ("learn/wall", n / wall), ("learn/par", cpu / wall)):
                rates[name].setdefault(key, []).append(v)
    med = {n: {k: statistics.median(v) for k, v in r.items()} for n, r in rates.items()}
    out(f"{rounds} rounds of {calls * c.gradient_steps} gradient steps per agent and part "
        f"(learn(): {per_cycle / c.gradient_steps:g} env transitions per gradient step); "
        f"buffer filled to {fill} transitions first\n")
    out("| measure | SB3 | Lean | SBX | SBX / Lean | SBX / SB3 |")
    out("|---|---:|---:|---:|---:|---:|")
    for key, label in (("train/cpu", "train() alone, gradient steps / CPU s"),
                       ("train/wall", "train() alone, gradient steps / wall s"),
                       ("learn/cpu", "learn() end to end, gradient steps / CPU s"),
                       ("learn/wall", "learn() end to end, gradient steps / wall s")):
        v = [med[n][key] for n in NAMES]
        out(f"| {label} | {v[0]:.0f} | {v[1]:.0f} | {v[2]:.0f} | **{v[2] / v[1]:.2f}×** | {v[2] / v[0]:.2f}× |")
    for key, label in (("train_cpu", "first train() call, CPU s (JAX: trace + compile)"),
                       ("learn_cpu", "first learn() past the fill (5 cycles), CPU s"),
                       ("train_wall", "first train() call, wall s"),
                       ("fill", f"filling the buffer ({fill} env transitions, no update), CPU s")):
        v = [first[n][key] for n in NAMES]
        out(f"| {label} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} | | |")
    out("\nper round (gradient steps / CPU s; CPU / wall, >1 would mean more than one thread):")
    for name in NAMES:
        for part in ("train", "learn"):
            r = rates[name]
            out(f"  {name:4s} {part}  " + "  ".join(f"{x:6.0f}" for x in r[f"{part}/cpu"])
                + "   cpu/wall " + " ".join(f"{x:.2f}" for x in r[f"{part}/par"]))
    return med


def jax_state(agent) -> np.ndarray:
    """Every float of an SBX agent's training state (parameters, target parameters, Adam
    states; SAC: the actor's and α's too), flat."""
    pol = agent.policy
    st = [pol.qf_state]
    if hasattr(agent, "ent_coef_state"):
        st += [pol.actor_state, agent.ent_coef_state]
    return np.concatenate([np.ravel(np.asarray(x, dtype=np.float64)) for x in jax.tree_util.tree_leaves(st)])


def resume_check(out: Lines) -> None:
    """Determinism and exact resume of SBX's SAC (Pendulum-v1) and DQN (Acrobot-v1): two
    agents of one seed after 600 steps; ``save``/``load`` (and the replay buffer) of one, then
    one ``train()`` of 20 steps on it and on its loaded copy from the same numpy RNG state,
    without and with the algorithm's JAX key (``agent.key``) copied over."""
    import io

    import gymnasium as gym
    from stable_baselines3.common.logger import configure

    out("\n## SBX determinism and resume (MLP(128, 128), 20 gradient steps every 10 env steps)")
    for cls, env_id in ((sbx.SAC, "Pendulum-v1"), (sbx.DQN, "Acrobot-v1")):
        def trained():
            agent = cls("MlpPolicy", gym.make(env_id), learning_starts=200, batch_size=128,
                        train_freq=10, gradient_steps=20, policy_kwargs={"net_arch": [128, 128]},
                        seed=0, verbose=0)
            agent.learn(600)
            return agent

        a, b = trained(), trained()
        out(f"{cls.__name__} on {env_id}: two agents of seed 0 after 600 steps: max |Δ| "
            f"{np.abs(jax_state(a) - jax_state(b)).max():g}")
        for copy_key in (False, True):
            a = trained()  # the uninterrupted agent (deterministic: the line above)
            zipped, buf = io.BytesIO(), io.BytesIO()
            a.save(zipped)
            a.save_replay_buffer(buf)
            zipped.seek(0)
            buf.seek(0)
            d = cls.load(zipped, env=a.get_env())
            d.load_replay_buffer(buf)
            d.set_logger(configure(None, [""]))  # load() leaves none; learn() would set one
            loaded = np.abs(jax_state(a) - jax_state(d)).max()
            same_buf = np.array_equal(a.replay_buffer.observations, d.replay_buffer.observations)
            key_kept = bool(np.array_equal(np.asarray(a.key), np.asarray(d.key)))
            if copy_key:
                d.key = a.key
            rng = np.random.get_state()
            for agent in (a, d):  # the buffer samples from numpy's global RNG
                np.random.set_state(rng)
                agent.train(gradient_steps=20, batch_size=128)
            out(f"  save/load{' + agent.key set' if copy_key else ''}: state max |Δ| {loaded:g}, "
                f"buffer equal {same_buf}, agent.key restored by load {key_kept}; after one "
                f"train() of 20 steps: max |Δ| {np.abs(jax_state(a) - jax_state(d)).max():g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dqn-chunk", type=int, default=1500, help="DQN gradient steps per agent and part")
    ap.add_argument("--sac-chunk", type=int, default=400, help="SAC gradient steps per agent and part")
    ap.add_argument("--only", nargs="*", choices=sorted(GUIDES_RUN), default=sorted(GUIDES_RUN))
    ap.add_argument("--fit-steps", type=int, default=300, help="gradient-step cap of the model fit")
    for kind in GUIDES_RUN:
        ap.add_argument(f"--{kind}-set", nargs="*", default=[], metavar="KEY=VALUE",
                        help=f"config overrides for the {kind.upper()} guide (e.g. guide.train_freq=16)")
    ap.add_argument("--resume-check", action="store_true",
                    help="also check SBX's determinism and save/load resume (no timing)")
    ap.add_argument("--out", help="also write the printed lines to this file")
    args = ap.parse_args()
    if args.rounds < 1 or min(args.dqn_chunk, args.sac_chunk, args.fit_steps) < 1:
        raise SystemExit("--rounds, --*-chunk and --fit-steps must be >= 1")
    torch.set_num_threads(1)
    out = Lines()
    out(f"torch {torch.__version__} (1 thread), stable-baselines3 {sb3.__version__}, sbx "
        f"{sbx.__version__}, jax {jax.__version__} ({jax.devices()[0].platform}, "
        f"XLA_FLAGS={os.environ['XLA_FLAGS']!r}); {machine()}")
    c0, w0 = clocks()
    for kind in args.only:
        bench(kind, args.rounds, args.dqn_chunk if kind == "dqn" else args.sac_chunk,
              args.fit_steps, getattr(args, f"{kind}_set"), out)
    if args.resume_check:
        resume_check(out)
    cpu, wall = since((c0, w0))
    out(f"\ntotal {wall:.0f} s wall, {cpu:.0f} s CPU; {machine()}")
    out.write(args.out)


if __name__ == "__main__":
    main()
