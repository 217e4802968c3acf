"""Table rows and their Markdown / CSV / terminal renderings."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from gne.report.aggregate import DASH, Pooled, fmt_pm, fmt_pooled
from gne.report.spec import Ref


@dataclass
class TableRow:
    env: str
    agent: str
    pooled: Pooled = field(default_factory=Pooled)
    rbar: Optional[float] = None
    budget: Optional[dict[str, int]] = None  # N, T, n, L
    paper: Optional[Ref] = None
    status: str = ""  # "", "unavailable: ...", "not run (needs GPU)", "failed: ...", ...
    variant: str = ""  # the params that tell apart rows with the same agent name
    histories: dict[int, list[float]] = field(default_factory=dict)  # seed -> MR(τ)
    run_ids: dict[int, str] = field(default_factory=dict)  # seed -> MLflow run id
    wall_min: list[float] = field(default_factory=list)  # per seed: its episodes' summed wall minutes
    decision_ms: list[float] = field(default_factory=list)  # per seed, mean per real step
    cpu_min: list[float] = field(default_factory=list)  # per seed: its episodes' summed CPU minutes

    @property
    def budget_str(self) -> str:
        b = self.budget
        return DASH if not b else ", ".join(f"{k}={v}" for k, v in b.items())

    @property
    def label(self) -> str:
        return f"{self.agent} [{self.variant}]" if self.variant else self.agent


def _paper_cells(ref: Optional[Ref]) -> tuple[str, str]:
    if ref is None or ref.mar is None:
        return DASH, DASH
    return fmt_pm(ref.mar, ref.mar_ci, "mar"), fmt_pm(ref.mrcp, ref.mrcp_ci, "mrcp")


def _rbar_str(r: Optional[float]) -> str:
    return "r̄" if r is None else f"{r:g}"


def cells(row: TableRow, with_paper: bool, worst: bool = False) -> dict[str, str]:
    mar, mrcp = fmt_pooled(row.pooled)
    out = {"agent": row.label, "MAR ↑": mar}
    if worst:  # what an engineer's one campaign may meet
        out["worst MAR"] = f"{min(row.pooled.mar):.3f}" if row.pooled.m else DASH
    out |= {"MRCP ↓": mrcp, "seeds": str(row.pooled.m)}
    if with_paper:
        out["paper MAR"], out["paper MRCP"] = _paper_cells(row.paper)
    out["budget (N,T,n,L)"] = row.budget_str
    wall, ms, cpu = finite_median(row.wall_min), finite_median(row.decision_ms), finite_median(row.cpu_min)
    out["min/seed"] = DASH if wall is None else f"{wall:.1f}"
    out["CPU min/seed"] = DASH if cpu is None else f"{cpu:.1f}"
    # 0: nothing timed the decisions (model-free rows: SB3's own loop acts)
    out["ms/step"] = DASH if ms is None or ms == 0 else f"{ms:.2f}"
    out["status"] = row.status
    return out


def finite_median(values: Sequence[float]) -> Optional[float]:
    """The median of the values that are not NaN (a run that could not be timed); None if none."""
    v = [x for x in values if x == x]  # drop NaN
    return float(np.median(v)) if v else None  # of two seeds: their mean


def _md_table(records: list[dict[str, str]]) -> list[str]:
    keys = list(records[0])
    if not any(r["status"] for r in records):
        keys.remove("status")
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(keys) + " |", "|" + "|".join("---" for _ in keys) + "|"]
    lines += ["| " + " | ".join(esc(r[k]) for k in keys) + " |" for r in records]
    return lines


def sections(rows: Sequence[TableRow]) -> list[tuple[str, list[TableRow]]]:
    """Rows by env, in first-appearance order."""
    out: dict[str, list[TableRow]] = {}
    for r in rows:
        out.setdefault(r.env, []).append(r)
    return list(out.items())


def on_test_episodes(rows: Sequence[TableRow]) -> bool:
    """Every row with seeds was scored on test episodes (planning on the true dynamics,
    model=oracle: nothing learned); a row not run counts neither way."""
    scored = [r for r in rows if r.pooled.m]
    return bool(scored) and all(r.pooled.test for r in scored)


def markdown(rows: Sequence[TableRow], title: str = "", notes: Sequence[str] = (),
             with_paper: bool = True, worst: bool = False) -> str:
    """One table per env; the MRCP header names r̄ when the env's rows agree on it; ``worst``:
    a column of the lowest seed's MAR."""
    lines = [f"## {title}", ""] if title else []
    for env, group in sections(rows):
        rbars = {r.rbar for r in group if r.rbar is not None}
        rbar = rbars.pop() if len(rbars) == 1 else None
        records = []
        for r in group:
            c = cells(r, with_paper, worst)
            if rbar is None and r.rbar is not None:  # mixed r̄ within an env: say it per row
                c["MRCP ↓"] = f"{c['MRCP ↓']} (r̄={r.rbar:g})"
            records.append(c)
        mrcp_head = f"MRCP({_rbar_str(rbar)}) ↓"
        records = [{(mrcp_head if k == "MRCP ↓" else k): v for k, v in c.items()} for c in records]
        lines += [f"### {env}", ""] + _md_table(records) + [""]
    if notes:
        lines += [f"- {n}" for n in notes] + [""]
    if on_test_episodes(rows):
        score = ("MAR: mean reward of the test episodes (every episode after the random one: "
                 "nothing is learned), per seed; MRCP: not meaningful. Cells:")
    else:
        score = ("MAR: mean reward over the last ⌊N/2⌋ episodes, per seed; MRCP(r̄): system-access "
                 "steps before the first episode whose centred 5-episode mean exceeds r̄, per seed "
                 "(inf: never). Cells:")
    worst_s = "worst MAR: the lowest seed's. " if worst else ""
    lines.append(score + " mean ± 1.645·s/√m over the m seeds (– : one seed). " + worst_s + "min/seed: "
                 "median over seeds of a run's wall minutes (its episodes' summed: not the time an "
                 "interrupted run lay stopped); CPU min/seed: the same of its process's CPU minutes "
                 "(at threads=1 what a run cost where others shared the cores, which its wall "
                 "minutes are not); ms/step: median over seeds of the mean decision time per real step.")
    return "\n".join(lines) + "\n"


def _num(x: Optional[float]) -> Optional[float]:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


def dataframe(rows: Sequence[TableRow], worst: bool = False) -> pd.DataFrame:
    """Machine-readable: numbers per column (inf for an MRCP never reached, empty for n/a);
    ``worst``: a ``mar_worst`` column after ``mar_ci90``."""
    recs = []
    for r in rows:
        p = r.pooled
        mar, mar_ci = p.mar_mean_ci if p.m else (None, None)
        mrcp, mrcp_ci = p.mrcp_mean_ci if p.m else (None, None)
        ref = r.paper or Ref()
        b = r.budget or {}
        recs.append({
            "env": r.env, "agent": r.agent, "variant": r.variant,
            "mar": _num(mar), "mar_ci90": _num(mar_ci),
            **({"mar_worst": min(p.mar) if p.m else None} if worst else {}),
            "mrcp": _num(mrcp), "mrcp_ci90": _num(mrcp_ci),
            "rbar": r.rbar, "seeds": p.m, "seed_list": " ".join(map(str, p.seeds)),
            "mrcp_reached": p.reached,
            "paper_mar": ref.mar, "paper_mar_ci90": ref.mar_ci,
            "paper_mrcp": ref.mrcp, "paper_mrcp_ci90": ref.mrcp_ci,
            "N": b.get("N"), "T": b.get("T"), "n": b.get("n"), "L": b.get("L"),
            "status": r.status,
            "wall_min_median": finite_median(r.wall_min), "decision_ms_median": finite_median(r.decision_ms),
            "cpu_min_median": finite_median(r.cpu_min),
            "mar_per_seed": " ".join(f"{v:.6g}" for v in p.mar),
            "mrcp_per_seed": " ".join(f"{v:.6g}" for v in p.mrcp),
        })
    df = pd.DataFrame.from_records(recs)
    for c in ("N", "T", "n", "L"):  # integers with blanks, not floats
        df[c] = df[c].astype("Int64")
    return df


def write(rows: Sequence[TableRow], prefix: Path, title: str = "", notes: Sequence[str] = (),
          with_paper: bool = True, worst: bool = False) -> tuple[Path, Path]:
    """``prefix``.md and ``prefix``.csv (written to a temporary name, then moved)."""
    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    md, csv = prefix.with_name(prefix.name + ".md"), prefix.with_name(prefix.name + ".csv")
    for path, text in ((md, markdown(rows, title, notes, with_paper, worst)),
                       (csv, dataframe(rows, worst).to_csv(index=False))):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    return md, csv
