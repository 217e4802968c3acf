"""``python -m gne.report.verify`` (``make verify``): every committed table and figure made again
from the run archive alone, and compared with what is committed.

On a clean copy — a fresh temporary sqlite store, the run archive ``experiments/runs`` and the
results ``experiments/results`` as committed (``git archive HEAD``; ``--worktree``: the files
as they lie now, e.g. before committing them) — it restores the archive, then makes every
committed artifact as ``make <name> DRY=1 OUT=<temporary prefix>`` does
(:func:`gne.report.make.make` at the seeds its first note names, as ``SEEDS=`` would: the
same plan, collect and write) and compares each committed ``<name>.md``, ``<name>.csv``,
``<name>.series.csv`` and ``<name>.rows.json`` (the rows' config hashes behind the UI's summary
runs, :mod:`gne.report.summary`) with the one made. ``<name>.quick`` files are made with ``--quick``.

Ignored, and nothing else: the store's name in the first note (``- seeds …; <store>,
experiment …``), since the committed file names the store it was made from and this one reads
a temporary store, and a number's last bits: numbers are compared to a relative 1e-12
(:func:`same_data`), since numpy's SIMD reductions round the 17th digit of a mean differently
on AVX2 and AVX512 CPUs. The run-time note and the min/seed and ms/step columns are compared: they
are read from the archived runs' metrics, the same on every machine. The PNGs are not
compared (their bytes depend on matplotlib's version and fonts; their data are the CSVs).

An artifact whose plan still has runs to make (``plan: … run N``: runs missing from the
archive, rows marked GPU work excepted) cannot be compared — its dry run writes ``dry run: N
seed(s) to run`` statuses — and fails as ``incomplete: N run(s) missing from the archive``
unless :data:`KNOWN_INCOMPLETE` names it. A committed file no artifact writes fails unless
:data:`FROZEN` names it. Exit 1 on any failure: a unified diff per differing file, then one
summary line.

    python -m gne.report.verify                     # HEAD's archive and results
    python -m gne.report.verify --worktree table6   # one artifact, the files as they are now
"""
from __future__ import annotations

import argparse
import contextlib
import difflib
import io
import math
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence, TextIO

from gne.report.make import make
from gne.report.plan import RowPlan
from gne.report.spec import Experiment, available, load_experiment
from gne.report.write import RESULTS
from gne.store import archive as run_archive
from gne.store import project_root

RUNS = "experiments/runs"
# an artifact's data files (its rows' config hashes in .rows.json); its .png is not compared
DATA = (".md", ".csv", ".series.csv", ".rows.json")

# Committed artifacts whose runs are not all in the archive yet, and why: they are reported,
# not compared, and do not fail. The goal (issue #32) is to empty this; an artifact that
# becomes whole is compared whether listed or not.
KNOWN_INCOMPLETE: dict[str, str] = {
    "agent": "its Q-heads row 2 of its 3 seeds archived; make agent runs the third (resumable)",
}

# Committed files that no artifact makes again by design: a record of runs that are lost.
FROZEN: dict[str, str] = {
    "table6.s7-9": "Table 6's first measurement, kept as it was; its store was lost before the archive existed",
}

# the first note of every artifact: "seeds 0,1,2; <store>, experiment 'gne'"
_STORE_NOTE = re.compile(r"^(- seeds [^;\n]*; ).*(, experiment '[^'\n]*')$", re.MULTILINE)
_SEEDS_NOTE = re.compile(r"^- seeds ([0-9,]+); ", re.MULTILINE)


@dataclass
class Target:
    """A committed artifact: its files' stem in the results folder and how it is made."""

    stem: str  # "table1", "table1.quick"
    experiment: Experiment
    quick: bool = False


@dataclass
class Outcome:
    stem: str
    state: str  # identical | differs | incomplete | known incomplete | error
    detail: str = ""
    diffs: list[str] = field(default_factory=list)  # one unified diff per differing file
    seconds: float = 0.0

    @property
    def failed(self) -> bool:
        return self.state in ("differs", "incomplete", "error")


def normalized(text: str) -> str:
    """An artifact's text with what may differ between stores taken out (the store's name)."""
    return _STORE_NOTE.sub(r"\1<store>\2", text)


def stems(results: Path) -> list[str]:
    """The artifacts committed in ``results``: the stems of its data files."""
    out = set()
    for p in results.iterdir():
        for ext in sorted(DATA, key=len, reverse=True):  # .series.csv before .csv
            if p.is_file() and p.name.endswith(ext):
                out.add(p.name[: -len(ext)])
                break
    return sorted(out)


def targets(names: Sequence[str], frozen: Mapping[str, str]) -> tuple[list[Target], list[str]]:
    """The artifacts that make these stems again, and the stems none makes (nor frozen)."""
    known, out, unknown = set(available()), [], []
    for stem in names:
        if stem in frozen:
            continue
        name, _, variant = stem.partition(".")
        if name in known and variant in ("", "quick"):
            out.append(Target(stem, load_experiment(name), quick=variant == "quick"))
        else:
            unknown.append(stem)
    return out, unknown


def committed_seeds(target: Target, results: Path) -> Optional[tuple[int, ...]]:
    """The seeds a committed artifact was made at (its first note) where they are not its
    experiment's (``make --seeds``, e.g. a one-seed quick table); None: the experiment's own,
    rows with seeds of their own keeping them, as ``make`` without ``--seeds``."""
    md = results / f"{target.stem}.md"
    found = _SEEDS_NOTE.search(md.read_text(encoding="utf-8")) if md.is_file() else None
    seeds = tuple(int(s) for s in found.group(1).split(",")) if found else None
    return seeds if seeds != tuple(target.experiment.seeds) else None


_NUMBER = re.compile(r"-?\d+\.\d+(?:[eE][-+]?\d+)?")


def same_data(a: str, b: str, rel: float = 1e-12) -> bool:
    """Two data files' texts equal but for their numbers' last bits: the same text between
    the decimal numbers, and each pair of numbers within ``rel`` of each other."""
    if a == b:
        return True
    xs, ys = _NUMBER.findall(a), _NUMBER.findall(b)
    return (_NUMBER.split(a) == _NUMBER.split(b) and len(xs) == len(ys)
            and all(math.isclose(float(x), float(y), rel_tol=rel) for x, y in zip(xs, ys, strict=True)))


def compare(results: Path, made: Path, stem: str) -> list[str]:
    """A unified diff per data file of ``stem`` that differs (or exists on one side only)."""
    diffs = []
    for ext in DATA:
        name = stem + ext
        old, new = results / name, made / name
        if not old.is_file() and not new.is_file():
            continue
        a = normalized(old.read_text(encoding="utf-8")) if old.is_file() else ""
        b = normalized(new.read_text(encoding="utf-8")) if new.is_file() else ""
        if not same_data(a, b):
            lines = difflib.unified_diff(a.splitlines(), b.splitlines(), lineterm="",
                                         fromfile=f"committed/{name}" if old.is_file() else "/dev/null",
                                         tofile=f"from-archive/{name}" if new.is_file() else "/dev/null")
            diffs.append("\n".join(lines))
    return diffs


def missing_runs(plans: Sequence[RowPlan]) -> tuple[int, list[str]]:
    """The runs a dry run would make (``plan: … run N``: GPU rows skipped, as without --gpu)
    and the labels of their rows."""
    todo = [rp for rp in plans if not rp.unavailable and not rp.gpu_skipped and rp.to_run]
    return sum(len(rp.to_run) for rp in todo), [rp.row.label for rp in todo]


def check(target: Target, uri: str, archive: Path, results: Path, made: Path,
          known: Mapping[str, str], verbose: bool = False) -> Outcome:
    """Make one artifact from the archive (dry run into ``made``) at the seeds it was committed
    with, and compare it."""
    t0 = time.perf_counter()
    plans: list[RowPlan] = []
    log = io.StringIO()
    try:
        with contextlib.redirect_stdout(sys.stdout if verbose else log):
            make(target.experiment, uri, seeds=committed_seeds(target, results),
                 quick=target.quick, dry_run=True,
                 out=str(made / target.stem), archive=archive, plans_out=plans)
    except (Exception, SystemExit) as err:  # noqa: BLE001  (reported; the other artifacts go on)
        tail = "\n".join(log.getvalue().splitlines()[-20:])
        return Outcome(target.stem, "error", f"{type(err).__name__}: {err}", [tail] if tail else [],
                       time.perf_counter() - t0)
    n, rows = missing_runs(plans)
    seconds = time.perf_counter() - t0
    if n:
        shown = "; ".join(rows[:3]) + (f"; +{len(rows) - 3} more" if len(rows) > 3 else "")
        detail = f"{n} run(s) missing from the archive (rows: {shown})"
        if target.stem in known:
            return Outcome(target.stem, "known incomplete", f"{detail}; listed: {known[target.stem]}",
                           seconds=seconds)
        return Outcome(target.stem, "incomplete", detail, seconds=seconds)
    reused = sum(len(rp.reuse) for rp in plans)
    diffs = compare(results, made, target.stem)
    files = [target.stem + ext for ext in DATA if (results / (target.stem + ext)).is_file()]
    listed = "; whole now: take it off KNOWN_INCOMPLETE" if target.stem in known else ""
    detail = f"{reused} run(s) reused; {', '.join(files)}{listed}"
    return Outcome(target.stem, "differs" if diffs else "identical", detail, diffs, seconds)


def verify(todo: Sequence[Target], results: Path, archive: Path, uri: Optional[str] = None,
           known: Mapping[str, str] = KNOWN_INCOMPLETE, unknown: Sequence[str] = (),
           verbose: bool = False, out: Optional[TextIO] = None) -> int:
    """Restore ``archive`` into a fresh store (``uri``, else a temporary sqlite file), make every
    target from it and compare it with its files in ``results``.

    Args:
        todo: the artifacts to check.
        results: the folder of the committed ``<stem>.md`` / ``.csv`` / ``.series.csv``.
        archive: the run archive (a copy: restoring takes a lock file in it).
        uri: an empty store; None: a new sqlite file in a temporary folder.
        known: stems allowed to be incomplete, and why.
        unknown: committed stems no artifact makes (each a failure).
        verbose: stream every make's own output.
        out: where the report goes (default: stdout).

    Returns:
        The exit status: 1 if any file differs, any artifact is incomplete and not in
        ``known``, fails to make, or is unknown; else 0.
    """
    out = out or sys.stdout
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="gne-verify-") as tmp:
        uri = uri or f"sqlite:///{Path(tmp) / 'mlflow.db'}"
        n = run_archive.restore(uri, archive)
        print(f"verify: restored {n} run(s) from the archive into a fresh store "
              f"({time.perf_counter() - t0:.0f} s)", file=out, flush=True)
        made = Path(tmp) / "made"
        outcomes = []
        for target in todo:
            o = check(target, uri, archive, results, made, known, verbose)
            outcomes.append(o)
            print(f"{o.stem}: {o.state}: {o.detail} ({o.seconds:.0f} s)", file=out, flush=True)
            for d in o.diffs:
                print(d, file=out)
    for stem in unknown:
        print(f"{stem}: no artifact makes it (experiments/{stem.partition('.')[0]}.py, "
              f"or gne.report.verify.FROZEN with why)", file=out)
    count = {s: sum(o.state == s for o in outcomes)
             for s in ("identical", "differs", "incomplete", "known incomplete", "error")}
    failed = sum(o.failed for o in outcomes) + len(unknown)
    summary = ", ".join(f"{v} {k}" for k, v in count.items() if v)
    summary += f", {len(unknown)} unknown" if unknown else ""
    print(f"verify: {'FAILED' if failed else 'ok'}: {len(outcomes)} artifact(s): {summary or 'none'} "
          f"({time.perf_counter() - t0:.0f} s)", file=out, flush=True)
    return 1 if failed else 0


def committed(root: Path, dest: Path) -> Optional[str]:
    """HEAD's run archive and results, extracted under ``dest``; returns HEAD's short hash, or
    None where ``root`` is not a git checkout."""
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode != 0:
        return None
    with subprocess.Popen(["git", "-C", str(root), "archive", "--format=tar", "HEAD", "--", RUNS, RESULTS],
                          stdout=subprocess.PIPE) as proc:
        assert proc.stdout is not None
        with tarfile.open(fileobj=proc.stdout, mode="r|") as tar:
            tar.extractall(dest, filter="data")
    if proc.returncode != 0:
        raise SystemExit(f"error: git archive HEAD {RUNS} {RESULTS} failed (exit {proc.returncode})")
    return head.stdout.strip()


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gne.report.verify", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("names", nargs="*", help="committed artifacts (file stems) to check (default: all)")
    p.add_argument("--worktree", action="store_true",
                   help="the archive and results as they lie now, not as HEAD has them")
    p.add_argument("-v", "--verbose", action="store_true", help="show each make's own output")
    a = p.parse_args(argv)
    root = project_root()
    with tempfile.TemporaryDirectory(prefix="gne-verify-copy-") as tmp:
        copy = Path(tmp)
        head = None if a.worktree else committed(root, copy)
        if head is None:
            shutil.copytree(root / RUNS, copy / RUNS)
            shutil.copytree(root / RESULTS, copy / RESULTS)
        results, archive = copy / RESULTS, copy / RUNS
        print(f"verify: the archive and results of {f'HEAD {head}' if head else 'the working tree'}",
              flush=True)
        names = stems(results)
        if a.names:
            if absent := sorted(set(a.names) - set(names)):
                raise SystemExit(f"error: not committed in {RESULTS}: {', '.join(absent)}")
            names = [n for n in names if n in a.names]
        todo, unknown = targets(names, FROZEN)
        for stem in names:
            if stem in FROZEN:
                print(f"{stem}: frozen, not compared: {FROZEN[stem]}")
        return verify(todo, results, archive, unknown=unknown, verbose=a.verbose)


if __name__ == "__main__":
    sys.exit(main())
