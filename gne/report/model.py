"""``python -m gne.report.model runs:/<run_id>``: the digital twin a fit produced, for the
engineer to inspect before a live test.

For every held-out episode of a ``gne.fit`` run (artifact folder ``heldout/``: the logged
episode and the predictions of the model fitted without it), one figure plots, per
observable, the logged trajectory against the model's one-step and H-step predictions;
the markdown tabulates the run's held-out one-step and H-step RMSE per observable. PNG +
markdown, as the other reports.
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path
from typing import Optional, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gne.models.prediction_errors import HELDOUT  # noqa: E402
from gne.store import store_client  # noqa: E402

DEFAULT_OUT = "reports"  # a folder of the working one, git-ignored: a report of a live test is no result


def run_id_of(ref: str) -> str:
    """The run id of a reference.

    Args:
        ref: ``runs:/<id>[/...]`` or a bare run id.
    Returns:
        the id; ValueError for anything else.
    """
    m = re.fullmatch(r"(?:runs:/)?([0-9a-f]{32})(?:/.*)?", ref.strip())
    if m is None:
        raise ValueError(f"{ref!r} is not runs:/<run_id> nor a run id")
    return m.group(1)


def plot_episode(data: dict[str, np.ndarray], title: str, path: Path) -> Path:
    """Logged vs predicted trajectories of one held-out episode, one panel per observable.

    Args:
        data: the episode's ``heldout/`` file (names, obs, H, one_step, h_step).
        title: the figure's title.
        path: the PNG to write.
    Returns:
        ``path``.
    """
    names, obs, H = [str(n) for n in data["names"]], data["obs"], int(data["H"])
    one, many = data["one_step"], data["h_step"]
    cols = 2
    rows = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.4 * rows), sharex=True, squeeze=False)
    t = np.arange(len(obs))
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        ax.plot(t, obs[:, j], color="black", lw=1.2, label="logged")
        ax.plot(t[1:1 + len(one)], one[:, j], color="tab:blue", lw=0.9, label="1-step prediction")
        if len(many):
            ax.plot(t[H:H + len(many)], many[:, j], color="tab:orange", lw=0.9, label=f"{H}-step prediction")
        ax.set_ylabel(name)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("t")
    axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def error_table(metrics: dict[str, float], names: Sequence[str]) -> str:
    """The held-out errors as a markdown table.

    Args:
        metrics: the run's metrics.
        names: the observables.
    Returns:
        one row per observable: its one-step and H-step RMSE.
    """
    horizons = sorted({k.split("_rmse/")[0] for k in metrics if "_rmse/" in k and not k.startswith("one_")})
    head = ["observable", "one-step RMSE", *(f"{h[4:]}-step RMSE" for h in horizons)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        cells = [metrics.get(f"one_step_rmse/{n}", float("nan")), *(metrics.get(f"{h}_rmse/{n}", float("nan"))
                                                                     for h in horizons)]
        lines.append(f"| {n} | " + " | ".join(f"{v:.4g}" for v in cells) + " |")
    return "\n".join(lines)


def model_report(ref: str, out: Path, uri: Optional[str] = None) -> Path:
    """Write the model report of a fit run.

    Args:
        ref: ``runs:/<id>[/actor]`` of a ``gne.fit`` run, or its id.
        out: the output prefix: ``<out>.md`` and one ``<out>.<episode>.png`` per held-out episode.
        uri: the tracking URI (None: the project's store).
    Returns:
        the markdown file.
    """
    client = store_client(uri)
    rid = run_id_of(ref)
    run = client.get_run(rid)
    if run.data.tags.get("gne.kind") != "fit":
        raise ValueError(f"run {rid} is not a gne.fit run (tag gne.kind={run.data.tags.get('gne.kind')!r})")
    m = run.data.metrics
    lines = [f"# Model report: {run.data.tags.get('gne.system')} ({run.data.tags.get('gne.agent')})", "",
             f"Run `{rid}`, fitted on {int(m.get('episodes', 0))} logged episodes "
             f"({int(m.get('transitions', 0))} transitions, logs sha256 "
             f"`{run.data.tags.get('gne.logs_sha256', '?')[:16]}`), "
             f"{int(m.get('holdout_episodes', 0))} held out.", ""]
    names: list[str] = []
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        files = [f.path for f in client.list_artifacts(rid, HELDOUT)]
        for f in sorted(files):
            local = Path(client.download_artifacts(rid, f, tmp))
            with np.load(local) as z:
                data = {k: z[k] for k in z.files}
            names = [str(n) for n in data["names"]]
            episode = local.stem
            png = plot_episode(data, f"held-out episode {episode}: logged vs predicted",
                               out.with_name(f"{out.name}.{episode}.png"))
            lines += [f"![held-out episode {episode}]({png.name})", ""]
    if not names:
        lines += ["No held-out episode (the fit ran with holdout=0 or on one episode): no errors.", ""]
    else:
        lines += ["Held-out errors (the model fitted without these episodes; the deployed model "
                  "is refitted on all of them):", "", error_table(m, names), ""]
    md = out.with_suffix(".md") if out.suffix != ".md" else out
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(lines))
    return md


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gne.report.model", description=__doc__.splitlines()[0])
    p.add_argument("run", help="runs:/<run_id> of a gne.fit run (or the bare run id)")
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: the project's store)")
    p.add_argument("--out", default=None, help=f"output prefix (default {DEFAULT_OUT}/model_<run_id>, git-ignored)")
    a = p.parse_args(argv)
    try:
        rid = run_id_of(a.run)
        out = Path(a.out) if a.out else Path(DEFAULT_OUT) / f"model_{rid[:8]}"
        md = model_report(a.run, out, a.uri)
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
