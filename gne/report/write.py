"""Writing an artifact: its table (Markdown + CSV) whatever its kind, then the figure of its
kind, through :data:`FIGURES` (``Experiment.kind`` -> writer; ``table`` has none).

A writer takes the experiment, its table rows, the PNG path, the store's URI (for figures
drawn from run artifacts) and the title, writes the PNG and returns its path, or None when
there is nothing to plot yet.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from gne.report.collect import selected_param_series
from gne.report.spec import Experiment
from gne.report.table import TableRow, markdown
from gne.report.table import write as write_table
from gne.store import project_root, resolve_uri, safe_uri

RESULTS = "experiments/results"

FigureWriter = Callable[[Experiment, Sequence[TableRow], Path, str, str], Optional[Path]]


def curves(exp: Experiment, table: Sequence[TableRow], png: Path, uri: str, title: str) -> Optional[Path]:
    """Learning curves (Fig. 6); rows named in ``options["dashed"]`` as a line at their MAR,
    ``options["episodes"]``: the first episodes only, ``options["panels"]``: label prefixes,
    a panel each."""
    from gne.report import plots

    return plots.learning_curves(table, png, title, dashed=exp.options.get("dashed", ()),
                                 episodes=exp.options.get("episodes"), panels=exp.options.get("panels", ()))


def grid(exp: Experiment, table: Sequence[TableRow], png: Path, uri: str, title: str) -> Optional[Path]:
    """MAR against n, one line per L (Fig. 9)."""
    from gne.report import plots

    return plots.grid(table, png, title)


def frontier(exp: Experiment, table: Sequence[TableRow], png: Path, uri: str, title: str) -> Optional[Path]:
    """MAR against each row's cost (``options["x"]``, else minutes per seed), one line per
    agent (the guide compute frontier)."""
    from gne.report import plots

    o = exp.options
    return plots.frontier(table, png, title, lines=o.get("lines", {}), x=o.get("x"), xlabel=o.get("xlabel", ""))


def selected_param(exp: Experiment, table: Sequence[TableRow], png: Path, uri: str,
                   title: str) -> Optional[Path]:
    """The winning rollout's parameter per timestep for some epochs (Fig. 8), read from the
    runs' traces; the series also go to ``<prefix>.series.csv``."""
    import pandas as pd

    from gne.report import plots

    opts = exp.options
    series, notes = {}, []
    for tr in table:
        row_series, row_notes = selected_param_series(tr, uri, opts.get("epochs", ("first", "middle", "last")))
        series.update({(f"{tr.agent}: {k}" if len(table) > 1 else k): v for k, v in row_series.items()})
        notes += row_notes
    for note in notes:
        print(f"fig: {note}")
    label = f"selected {opts.get('param', 'parameter')}"
    if opts.get("log"):  # temperatures span decades: average their log10
        series = {k: np.log10(np.clip(v, 1e-12, None)) for k, v in series.items()}
        label = f"log10 {label}"
    path = plots.selected_param(series, png, opts.get("window", 10), title, ylabel=label)
    if series:
        recs = [{"epoch": k, "t": t, "value": float(v)} for k, y in series.items() for t, v in enumerate(y)]
        csv = png.with_name(png.name.removesuffix(".png") + ".series.csv")
        pd.DataFrame.from_records(recs).to_csv(csv, index=False)
    return path


FIGURES: dict[str, Optional[FigureWriter]] = {
    "table": None,
    "curves": curves,
    "grid": grid,
    "frontier": frontier,
    "selected_param": selected_param,
}


def check_kind(exp: Experiment) -> None:
    """Refuse an unknown kind before anything is planned or run."""
    if exp.kind not in FIGURES:
        raise SystemExit(f"error: experiment {exp.name} has kind {exp.kind!r}; "
                         f"kinds: {', '.join(FIGURES)}")


def figure(exp: Experiment, table: Sequence[TableRow], prefix: Path, uri: str, title: str) -> None:
    check_kind(exp)
    writer = FIGURES[exp.kind]
    if writer is None:
        return
    path = writer(exp, table, prefix.with_name(prefix.name + ".png"), uri, title)
    print(f"wrote {path}" if path else f"{exp.name}: nothing to plot yet (no finished runs)")


def outputs_prefix(exp: Experiment, quick: bool, extra: Sequence[str], out: Optional[str]) -> Path:
    """``--out``, else experiments/results/<name>[.quick|.custom]."""
    if out:
        return Path(out)
    suffix = ".custom" if extra else ".quick" if quick else ""
    return project_root() / RESULTS / f"{exp.name}{suffix}"


def store_label(uri: str) -> str:
    """The store as an artifact's notes name it, without any machine's absolute path (the
    notes are committed): the default store, a sqlite file under the project by its relative
    path, any other sqlite file by its name alone, a server by its URI without password.

    Args:
        uri: the tracking URI the artifact's runs were read from.

    Returns:
        A phrase such as ``the project's store mlflow.db`` or ``store sqlite:///runs/m.db``.
    """
    if not uri.startswith("sqlite:///"):
        return f"store {safe_uri(uri)}"
    db = Path(uri[len("sqlite:///"):]).resolve()
    if db == Path(resolve_uri(None)[len("sqlite:///"):]).resolve():
        return "the project's store mlflow.db"
    try:
        return f"store sqlite:///{db.relative_to(project_root().resolve()).as_posix()}"
    except ValueError:
        return f"a sqlite store {db.name} outside the project"


def protocol(exp: Experiment, quick: bool, extra: Sequence[str]) -> str:
    """What the title says the runs are: paper protocol, quick: ..., custom: ..."""
    parts = []
    if quick:
        parts.append("quick: " + " ".join(exp.quick))
    if extra:
        parts.append("custom: " + " ".join(extra))
    return "; ".join(parts) if parts else "paper protocol"


def write_artifact(exp: Experiment, table: Sequence[TableRow], prefix: Path, uri: str, title: str,
                   notes: Sequence[str]) -> None:
    """``prefix``.md / .csv (printed too), then the kind's figure ``prefix``.png;
    ``exp.options["worst"]``: a worst-seed MAR column."""
    worst = bool(exp.options.get("worst", False))
    md, csv = write_table(table, prefix, title, notes, worst=worst)
    print("\n" + markdown(table, title, notes, worst=worst))
    print(f"wrote {md} and {csv}")
    figure(exp, table, prefix, uri, title)
