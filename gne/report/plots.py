"""Figures (matplotlib, Agg): learning curves (Fig. 6), selected ε per timestep (Fig. 8),
RSActor / CEM (n, L) grids (Figs. 9-10), the guide's compute frontier."""
from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence, Union

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from gne.report.aggregate import curve, seeds_label  # noqa: E402
from gne.report.table import TableRow, finite_median, on_test_episodes  # noqa: E402


def _title(ax: Axes, title: str) -> None:
    """A long title wrapped over lines, so that it does not squeeze the axes."""
    ax.set_title(textwrap.fill(title, 80), fontsize=10)


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)  # keep the extension for savefig
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


def panel_of(label: str, panels: Sequence[str]) -> str:
    """The first of ``panels`` (label prefixes) that ``label`` starts with; "" for none."""
    return next((p for p in panels if label.startswith(p)), "")


def learning_curves(rows: Sequence[TableRow], path: Path, title: str = "",
                    dashed: Sequence[str] = (), episodes: Union[int, Mapping[str, int], None] = None,
                    panels: Sequence[str] = ()) -> Optional[Path]:
    """Mean reward per episode, mean over seeds with a 90 % CI band, one curve per row, one
    panel per env; rows named in ``dashed`` are drawn as a dashed line at their MAR;
    ``episodes``: only τ = 0..episodes (longer runs drawn over their first episodes), one
    count for every env or one per env (an env not named: all its episodes);
    ``panels``: label prefixes, one panel per env and prefix (a row in the first its label
    starts with), the y axes shared within an env (rewards of two systems do not compare)."""
    rows = [r for r in rows if r.histories]
    if not rows:
        return None
    keys = list(dict.fromkeys((r.env, panel_of(r.label, panels)) for r in rows))
    fig, axes = plt.subplots(1, len(keys), figsize=(7 * len(keys), 4.5), squeeze=False)
    first: dict[str, Axes] = {}
    for ax, (env, panel) in zip(axes[0], keys, strict=True):
        if env in first:
            ax.sharey(first[env])
        first.setdefault(env, ax)
        last = episodes.get(env) if isinstance(episodes, Mapping) else episodes
        for r in (r for r in rows if (r.env, panel_of(r.label, panels)) == (env, panel)):
            hs = [r.histories[s][:None if last is None else last + 1] for s in sorted(r.histories)]
            if r.agent in dashed or r.label in dashed:
                mar, _ = r.pooled.mar_mean_ci
                if math.isfinite(mar):
                    ax.axhline(mar, ls="--", lw=1.2, color="gray", label=f"{r.label} (MAR)")
                continue
            tau, mean, ci, count = curve(hs)
            line, = ax.plot(tau, mean, lw=1.5, label=f"{r.label} ({seeds_label(len(hs))})")
            band = np.where(np.isnan(ci), 0.0, ci)
            ax.fill_between(tau, mean - band, mean + band, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("episode τ (0: random)")
        ax.set_ylabel("mean reward")
        ax.set_title(f"{env}: {panel}" if panel else env)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over the full windows ('valid'); x itself when too short."""
    x = np.asarray(x, dtype=float)
    if window <= 1 or len(x) < window:
        return x
    return np.convolve(x, np.ones(window) / window, mode="valid")


def selected_param(series: dict[str, np.ndarray], path: Path, window: int, title: str = "",
                   ylabel: str = "selected ε") -> Optional[Path]:
    """One curve per epoch: the winner's parameter per timestep, moving-averaged.

    ``series`` maps a label ("epoch 50 (τ=50)") to the per-timestep values, already
    averaged over seeds."""
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, y in series.items():
        sm = moving_average(y, window)
        offset = (len(y) - len(sm)) // 2
        ax.plot(np.arange(len(sm)) + offset, sm, label=label)
    ax.set_xlabel("timestep t")
    ax.set_ylabel(f"{ylabel} (moving average, window {window})")
    ax.grid(alpha=0.3)
    ax.legend()
    if title:
        _title(ax, title)
    return _save(fig, path)


def _budget(r: TableRow) -> dict[str, int]:
    """The budget of a row that has one (the grid keeps only those)."""
    assert r.budget is not None, f"{r.agent} has no budget"
    return r.budget


def grid(rows: Sequence[TableRow], path: Path, title: str = "") -> Optional[Path]:
    """MAR ± 90 % CI against n (log axis), one line per horizon L (a colour) and planner
    (a line style and a marker: the agent name before its budget, RSActor solid circles,
    CEMActor dashed squares: Fig. 10)."""
    pts = [r for r in rows if r.pooled.m and r.budget]
    if not pts:
        return None
    families = list(dict.fromkeys(r.agent.split("(")[0] for r in pts))
    styles = ("-", "--", ":", "-.")
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {L: cycle[i % len(cycle)] for i, L in enumerate(sorted({_budget(r)["L"] for r in pts}))}
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, family in enumerate(families):
        for L in sorted({_budget(r)["L"] for r in pts if r.agent.split("(")[0] == family}):
            sel = sorted((r for r in pts if _budget(r)["L"] == L and r.agent.split("(")[0] == family),
                         key=lambda r: _budget(r)["n"])
            n = [_budget(r)["n"] for r in sel]
            mean = np.array([r.pooled.mar_mean_ci[0] for r in sel])
            ci = np.array([r.pooled.mar_mean_ci[1] for r in sel])
            label = f"L={L}" if len(families) == 1 else f"{family} L={L}"
            ax.errorbar(n, mean, yerr=np.where(np.isnan(ci), 0.0, ci), marker="osD^"[k % 4], capsize=3,
                        ls=styles[k % len(styles)], color=colour[L], label=label)
    ax.set_xscale("log")
    ax.set_xlabel("rollouts per decision n")
    ax.set_ylabel("MAR (model=oracle: mean reward of the test episodes)" if on_test_episodes(pts)
                  else "MAR (mean reward of the last ⌊N/2⌋ episodes)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8 if len(families) > 1 else None)
    if title:
        _title(ax, title)
    return _save(fig, path)


def frontier(rows: Sequence[TableRow], path: Path, title: str = "",
             lines: Optional[dict[str, tuple[str, str]]] = None,
             x: Optional[dict[str, float]] = None, xlabel: str = "") -> Optional[Path]:
    """MAR ± 90 % CI against each row's cost, one line per agent (its points ordered by
    cost), the paper's MAR of each agent as a dashed line of the same colour (once per
    value). ``lines``: row label -> (line, point label); rows not in it are their own line.
    The cost is ``x[label]`` where given (e.g. the guide's budget: exact where minutes
    measured under different loads are not comparable), on a log axis labelled ``xlabel``,
    each point then annotated with its measured minutes, and beside it a second panel of
    the same lines against the median CPU minutes of a seed where every point has them;
    else the median wall minutes of a seed (summed episodes)."""
    lines = lines or {}
    pts = [r for r in rows if r.pooled.m and (r.label in x if x else r.wall_min)]
    if not pts:
        return None
    line = {r.label: lines.get(r.label, (r.label, ""))[0] for r in pts}
    point = {r.label: lines.get(r.label, (r.label, ""))[1] for r in pts}
    cpu = {r.label: finite_median(r.cpu_min) for r in pts}
    by_cpu = bool(x) and all(v is not None for v in cpu.values())
    fig, axes = plt.subplots(1, 2 if by_cpu else 1, figsize=(13, 4.8) if by_cpu else (7.5, 4.8), squeeze=False)
    if x:
        _frontier_panel(axes[0][0], pts, line, point, lambda r: float(x[r.label]), annotate=True)
        axes[0][0].set_xscale("log")
        axes[0][0].set_xlabel(xlabel or "cost")
    else:
        _frontier_panel(axes[0][0], pts, line, point, lambda r: float(np.median(r.wall_min)), annotate=False)
        axes[0][0].set_xlabel("minutes per seed (threads=1)")
    if by_cpu:
        _frontier_panel(axes[0][1], pts, line, point, lambda r: float(cpu[r.label] or 0.0), annotate=False)
        axes[0][1].set_xlabel("CPU minutes per seed (median, threads=1):\nwhat a seed cost, whatever shared the cores")
        # the panels draw the same lines: one legend under both, off the points
        fig.legend(*axes[0][0].get_legend_handles_labels(), loc="upper center", bbox_to_anchor=(0.5, -0.04),
                   ncol=3, fontsize=8)
    else:
        axes[0][0].legend(fontsize=8)
    if title:
        _title(axes[0][0], title)
    return _save(fig, path)


def _frontier_panel(ax: Axes, pts: Sequence[TableRow], line: dict[str, str], point: dict[str, str],
                    cost: Callable[[TableRow], float], annotate: bool) -> None:
    """One panel of :func:`frontier`: each agent's points by ``cost``, its paper MAR dashed;
    ``annotate``: each point's label carries its median wall minutes."""
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    drawn: set[float] = set()
    for k, agent in enumerate(dict.fromkeys(line[r.label] for r in pts)):
        sel = sorted((r for r in pts if line[r.label] == agent), key=cost)
        xs = [cost(r) for r in sel]
        mean = np.array([r.pooled.mar_mean_ci[0] for r in sel])
        ci = np.array([r.pooled.mar_mean_ci[1] for r in sel])
        colour = cycle[k % len(cycle)]
        ax.errorbar(xs, mean, yerr=np.where(np.isnan(ci), 0.0, ci), marker="o", capsize=3,
                    color=colour, label=f"{agent} ({sel[0].pooled.m} seeds)" if len(sel) == 1 else agent)
        for xi, yi, r in zip(xs, mean, sel, strict=True):
            text = point[r.label]
            if annotate and r.wall_min:
                text = f"{text} · {float(np.median(r.wall_min)):.0f} min".lstrip(" ·")
            if text:
                ax.annotate(text, (xi, yi), fontsize=8, xytext=(5, -12), textcoords="offset points")
        paper = sel[0].paper
        if paper is not None and paper.mar is not None and paper.mar not in drawn:
            drawn.add(paper.mar)
            ax.axhline(paper.mar, ls="--", color=colour, alpha=0.7, label=f"{agent}: paper")
    ax.set_ylabel("MAR")
    ax.grid(alpha=0.3)
