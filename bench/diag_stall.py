"""Why a G&E seed stalls: Table 1's Acrobot DQN-G&E seeds read from the run archive.

    MUJOCO_GL=disable .venv/bin/python bench/diag_stall.py [--stalled 2] [--episode 50]
        [--out docs/stall.png]

Reads, for each seed of Table 1's ``DQN(n=100,L=10)-Guide&Explore`` row, its archived
per-episode metrics (mean reward, the median temperature of the winning rollout, the model's
held-out NLL) and the archived trace of one episode (obs, actions, rewards and the winning
rollout's temperature at each of its T decisions), and prints what the stalled seed's system
does in that episode beside the others': the first link's swing (θ1 and its speed), the time
the tip spends near the top (r > 3 of at most 4) and at r > 2, the torques played, the winning
temperatures. It draws the four panels of docs/results.md's stall figure. Nothing is rerun:
the archive keeps traces of episodes 1, 50 and 100 and no guide checkpoints, so the guide's
value is seen through what the planner chose (a cold winner is the guide's own action).
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from gne.config import compose, config_hash  # noqa: E402
from gne.report.spec import load_experiment  # noqa: E402
from gne.store import project_root  # noqa: E402

ROW = "DQN(n=100,L=10)-Guide&Explore"


def archived_runs(root: Path) -> dict[int, Path]:
    """Table 1's G&E seeds: seed -> its archive folder (named by its config hash)."""
    exp = load_experiment("table1")
    row = next(r for r in exp.rows if r.label == ROW)
    out = {}
    for seed in exp.seeds:
        folder = root / config_hash(compose(*row.all_overrides(), f"seed={seed}"))
        if folder.is_dir():
            out[seed] = folder
    return out


def series(folder: Path, key: str) -> np.ndarray:
    """One archived metric per episode, ordered by its step."""
    m = json.loads((folder / "run.json").read_text())["metrics"][key]
    order = np.argsort(m["step"])
    return np.asarray(m["value"], dtype=float)[order]


def episode(folder: Path, ep: int) -> dict[str, np.ndarray]:
    """The archived trace of episode ``ep``: θ1, θ2, their speeds, actions, rewards, winner T."""
    z = np.load(folder / "traces" / f"episode_{ep:03d}.npz")
    o = z["obs"]
    return {"th1": np.arctan2(o[:, 1], o[:, 0]), "th2": np.arctan2(o[:, 3], o[:, 2]), "dth1": o[:, 4],
            "actions": z["actions"].astype(int), "rewards": z["rewards"], "T": z["info_winner_param"]}


def describe(seed: int, tr: dict[str, np.ndarray]) -> str:
    r, th1 = tr["rewards"], tr["th1"][1:]
    torques = np.bincount(tr["actions"], minlength=3)
    return (f"seed {seed}: mean r {r.mean():.3f}, r > 3 {np.mean(r > 3):4.0%}, r > 2 {np.mean(r > 2):4.0%}, "
            f"θ1 {np.degrees(th1.mean()):+6.1f}° ± {np.degrees(th1.std()):5.1f}°, max |θ̇1| "
            f"{np.abs(tr['dth1']).max():.1f}, torques −1/0/+1 {torques[0]}/{torques[1]}/{torques[2]}, "
            f"winner T median {np.median(tr['T']):.4f}, T > 0.05 {np.mean(tr['T'] > 0.05):4.0%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stalled", type=int, default=2)
    ap.add_argument("--episode", type=int, default=50)
    ap.add_argument("--archive", type=Path, default=project_root() / "experiments" / "runs")
    ap.add_argument("--out", type=Path, default=project_root() / "docs" / "stall.png")
    args = ap.parse_args()
    runs = archived_runs(args.archive)
    if args.stalled not in runs:
        raise SystemExit(f"error: seed {args.stalled} of {ROW} is not in {args.archive}")
    curves = {s: {k: series(f, k) for k in ("mean_reward", "winner_param_median", "valid_nll")}
              for s, f in runs.items()}
    print(f"episode {args.episode} of Table 1's {ROW}:")
    traces = {s: episode(f, args.episode) for s, f in runs.items()}
    for s, tr in traces.items():
        print("  " + describe(s, tr))
    st = curves[args.stalled]
    w = st["winner_param_median"]  # steps 1..N
    print(f"seed {args.stalled}, episodes 50-62: mean reward "
          + " ".join(f"{x:.2f}" for x in st["mean_reward"][50:63]))
    print("  winner T median " + " ".join(f"{x:.3f}" for x in w[49:62]))
    print("  held-out NLL    " + " ".join(f"{x:.1f}" for x in st["valid_nll"][49:62]))
    others = [s for s in runs if s != args.stalled]
    print(f"winner T median, episodes 10-54: seed {args.stalled} {np.median(w[9:54]):.4f}, the others "
          + ", ".join(f"{np.median(curves[s]['winner_param_median'][9:54]):.4f}" for s in others))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    for s, c in curves.items():
        stalled = s == args.stalled
        kw = dict(color="C3" if stalled else "0.6", lw=1.8 if stalled else 0.9, label=f"seed {s}" if stalled else None)
        ax[0, 0].plot(np.arange(len(c["mean_reward"])), c["mean_reward"], **kw)
        ax[0, 1].semilogy(np.arange(1, len(w) + 1), c["winner_param_median"], **kw)
        ax[1, 0].plot(np.arange(1, len(c["valid_nll"]) + 1), c["valid_nll"], **kw)
    ax[0, 0].plot([], [], color="0.6", label="seeds " + ", ".join(map(str, others)))
    ax[0, 0].set(title="mean reward per episode", xlabel="episode")
    ax[0, 0].legend()
    ax[0, 1].set(title="median temperature of the winning rollout", xlabel="episode")
    ax[1, 0].set(title="the model's held-out NLL after its fit", xlabel="episode")
    for a in (ax[0, 0], ax[0, 1], ax[1, 0]):
        a.axvspan(10, 55, color="C3", alpha=0.07)
    t = np.arange(len(traces[args.stalled]["th1"]))
    for s in (args.stalled, others[0]):
        ax[1, 1].plot(t, np.degrees(traces[s]["th1"]), color="C3" if s == args.stalled else "0.4",
                      lw=1.2, label=f"seed {s}")
    ax[1, 1].set(title=f"episode {args.episode}: the first link's angle θ1 (0° hangs down)",
                 xlabel="step", ylabel="θ1 (°)")
    ax[1, 1].legend()
    fig.suptitle(f"Table 1's Acrobot {ROW}: seed {args.stalled} stalls (shaded: episodes 10-55)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
