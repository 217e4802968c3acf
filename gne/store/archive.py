"""The run archive: the FINISHED runs behind the paper artifacts, kept in the repository so that
a table outlives its MLflow store (a lost ``mlflow.db`` otherwise means rerunning every run).

``python -m gne.report.make`` saves every run its artifact reuses into
``experiments/runs/<config hash>/`` and, before it plans, restores into the store every
archived run whose config hash has no FINISHED run there, so a table interrupted on one
machine (or store) goes on from the next with nothing but a clone of the repository.

A run is kept as ``run.json`` (its experiment, times, params, tags without the owner's, and
every metric's whole history: step, value, timestamp), its ``config.yaml``, and the traces of
its first, middle and last learning episodes (what Fig. 8 reads; about 7 KB each). The other
traces (≈ 0.75 MB a run at N=100) and the checkpoint stay in the store: an archived run can be
reported and reused, not resumed, and it is only archived once FINISHED. A record is
restored only while its config.yaml, read by the current code, hashes to its folder's name
(:mod:`gne.store.rehash`); one that does not is named on stderr and left where it is.

Restoring goes through MLflow's own client (create_run, log_batch, log_artifact,
set_terminated), so reuse, the report and the UI see a restored run as any other, tagged
``gne.restored_from`` (its folder) and ``gne.archived_run_id`` (its id in the store it left).

**How a run shows in the MLflow UI** (the functions below, shared with the recorder): each
system's runs of experiment ``E`` go to the MLflow experiment ``E/<system>``
(:func:`system_experiment`; runs that ``gne.run`` wrote to ``E`` itself are still found
there), so one chart holds one system's curves; tag ``gne.label`` names a run as the
tables print it plus the overrides that tell its config apart (:func:`label`),
``gne.overrides`` lists every override that differs from the system's defaults; paths under
the project root are stored relative to it (:func:`portable`). Records archived before
these tags existed are translated as they are restored, and ``python -m gne.store.archive
portable`` rewrites them in place as a run archived now is written (:func:`make_portable`:
the same translation, config.yaml's paths made relative too), so the committed records name no
machine's folders; it changes no config hash, metric or label, and a second pass changes nothing.

    python -m gne.store.archive save [--filter "tags.`gne.env` = 'acrobot'"]   # runs made by gne.run
    python -m gne.store.archive restore
    python -m gne.store.archive portable      # old records rewritten without absolute paths
"""
from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional, Sequence

import mlflow
from mlflow.entities import Metric, Param, Run
from mlflow.tracking import MlflowClient

from gne.errors import describe
from gne.store.display import (
    BASE_EXPERIMENT,
    LABEL_TAG,
    command_overrides,
    describe_experiment,
    display_tags,
    portable_values,
    relabelled,
    system_experiment,
)
from gne.store.location import prepare_store, project_root, resolve_uri, store_client
from gne.store.owners import CLAIM_TAGS
from gne.store.rehash import HASH_TAG, Rehasher, stale
from gne.store.runs import previous_runs

FORMAT = 1
RUN_FILE = "run.json"
RESTORED_TAG, ARCHIVED_ID_TAG = "gne.restored_from", "gne.archived_run_id"
PROGRESS_EVERY = 25
# a process's claim on a run, meaningless once the run is FINISHED (and wrong in another store)
NOT_KEPT = CLAIM_TAGS


def default_dir() -> Path:
    """The committed run archive, ``experiments/runs`` under the project root."""
    return project_root() / "experiments" / "runs"


def epoch_episodes(N: int) -> dict[str, int]:
    """The learning episodes called first, middle and last of a run of N (Fig. 8's epochs)."""
    return {"first": 1, "middle": max(1, N // 2), "last": N}


@contextlib.contextmanager
def _locked(root: Path) -> Iterator[None]:
    """One restorer, saver or rewriter at a time per archive: two report processes starting
    together would otherwise both import the same run, and a rewrite could undo a save."""
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _old_root(rec: dict[str, Any], root: Path) -> Optional[Path]:
    """The project root a record was made under, read off its ``tracking.archive`` (the
    archive's absolute path then) or its sqlite ``tracking.uri``; None if neither tells."""
    params = rec.get("params", {})
    try:
        inside = root.resolve().relative_to(project_root().resolve()).as_posix()
    except ValueError:
        inside = "experiments/runs"
    where = str(params.get("tracking.archive", ""))
    if where.startswith("/") and where.rstrip("/").endswith("/" + inside):
        return Path(where.rstrip("/")[: -len(inside) - 1] or "/")
    uri = str(params.get("tracking.uri", ""))
    if uri.startswith("sqlite:////") and uri.endswith("/mlflow.db"):
        return Path(uri[len("sqlite:///"):]).parent
    return None


def translated(rec: dict[str, Any], root: Path) -> dict[str, Any]:
    """An archived record as a run made now would store it: paths relative to the project
    root, and ``gne.label`` / ``gne.overrides`` / the run name where it has none."""
    old = _old_root(rec, root)
    roots = [old] if old is not None else []
    params = portable_values(rec.get("params", {}), roots)
    tags = portable_values(rec.get("tags", {}), roots)
    if LABEL_TAG not in tags and "gne.agent" in tags:
        shown = display_tags(tags["gne.agent"], params, command_overrides(tags.get("mlflow.source.name", "")),
                             tags.get("gne.env", ""), tags.get("gne.seed", params.get("seed", "")))
        tags.update(shown)
    return {**rec, "params": params, "tags": tags}


def _portable_yaml(text: str, old: Optional[Path]) -> str:
    """A record's config.yaml with its paths relative, as the recorder logs it now."""
    return portable_values({"yaml": text}, [old] if old else [])["yaml"]


# -- saving ----------------------------------------------------------------------------------
def record(client: MlflowClient, run: Run) -> dict[str, Any]:
    """What ``run.json`` holds of a run: everything the report and reuse read."""
    info, data = run.info, run.data
    metrics: dict[str, dict[str, list]] = {}
    for key in sorted(data.metrics):
        hist = sorted(client.get_metric_history(info.run_id, key), key=lambda m: (m.step, m.timestamp))
        metrics[key] = {"step": [m.step for m in hist], "value": [m.value for m in hist],
                        "timestamp": [m.timestamp for m in hist]}
    return {
        "format": FORMAT,
        "run_id": info.run_id,
        "experiment": client.get_experiment(info.experiment_id).name,
        "status": info.status,
        "start_time": info.start_time,
        "end_time": info.end_time,
        "params": portable_values(dict(sorted(data.params.items()))),
        "tags": portable_values({k: v for k, v in sorted(data.tags.items()) if k not in NOT_KEPT}),
        "metrics": metrics,
    }


def _artifacts(client: MlflowClient, run_id: str, N: Optional[int]) -> list[str]:
    """The run's artifacts that are kept: config.yaml and the first / middle / last traces."""
    names = ["config.yaml"]
    if N is not None:
        names += [f"traces/episode_{tau:03d}.npz" for tau in sorted(set(epoch_episodes(N).values()))]
    have = {f.path for f in client.list_artifacts(run_id)} | {
        f.path for f in client.list_artifacts(run_id, "traces")}
    return [n for n in names if n in have]


def _dumps(rec: dict[str, Any]) -> str:
    """One line per top-level key and per metric: diffable, and a third of indented JSON."""
    def line(k: str, v: Any) -> str:
        if k == "metrics":
            inner = ",\n".join(f"  {json.dumps(m)}: {json.dumps(h)}" for m, h in v.items())
            return f' "metrics": {{\n{inner}\n }}'
        return f" {json.dumps(k)}: {json.dumps(v, ensure_ascii=False)}"
    return "{\n" + ",\n".join(line(k, v) for k, v in sorted(rec.items())) + "\n}\n"


def save_run(client: MlflowClient, run_id: str, root: Path) -> Optional[Path]:
    """Archive one FINISHED run under ``root/<config hash>/``; returns the folder, or None when
    the archive already holds this run or the run it was restored from (or the run is not
    FINISHED or has no config hash)."""
    run = client.get_run(run_id)
    chash = run.data.tags.get(HASH_TAG)
    if run.info.status != "FINISHED" or not chash:
        return None
    with _locked(root):
        return _save_locked(client, run, root / chash)


def _save_locked(client: MlflowClient, run: Run, folder: Path) -> Optional[Path]:
    """:func:`save_run`'s work, the archive locked."""
    run_id = run.info.run_id
    old = folder / RUN_FILE
    if old.is_file():
        try:
            if json.loads(old.read_text()).get("run_id") in (run_id, run.data.tags.get(ARCHIVED_ID_TAG)):
                return None
        except ValueError:
            pass  # a corrupt record is replaced
    rec = record(client, run)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        N: Optional[int] = int(float(rec["params"]["budget.N"]))
    except (KeyError, ValueError):
        N = None
    with tempfile.TemporaryDirectory() as tmp:
        for name in _artifacts(client, run_id, N):
            dest = folder / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(client.download_artifacts(run_id, name, tmp), dest)
    _write_atomic(old, _dumps(rec))  # last: a folder with a run.json is whole
    return folder


def save(uri: Optional[str], run_ids: Sequence[str], root: Optional[Path] = None) -> list[Path]:
    """Archive these runs (those not yet archived); returns the folders written."""
    root = root or default_dir()
    client = store_client(uri)
    return [f for rid in dict.fromkeys(run_ids) if (f := save_run(client, rid, root)) is not None]


# -- restoring -------------------------------------------------------------------------------
def archived(root: Optional[Path] = None) -> list[dict[str, Any]]:
    """The archive's run records (``folder`` added), oldest first; an unreadable one is
    reported on stderr and skipped."""
    root = root or default_dir()
    out = []
    for path in root.glob(f"*/{RUN_FILE}"):
        try:
            rec = json.loads(path.read_text())
            if rec.get("format") != FORMAT:
                raise ValueError(f"format {rec.get('format')!r}, this gne reads {FORMAT}")
        except ValueError as err:
            print(f"archive: skipping {path}: {describe(err)}", file=sys.stderr)
            continue
        out.append({**rec, "folder": path.parent})
    return sorted(out, key=lambda r: (r["start_time"] or 0, r["run_id"]))


def restore_run(client: MlflowClient, exp_id: str, rec: dict[str, Any]) -> str:
    """Create one archived run in experiment ``exp_id``, FINISHED as it was (its paths and
    UI tags as :func:`translated` makes them); returns its new run id."""
    folder: Path = rec["folder"]
    try:
        where = str(folder.relative_to(project_root()))
    except ValueError:
        where = str(folder)
    old = _old_root(rec, folder.parent)  # read before the translation takes the paths out
    rec = translated(rec, folder.parent)
    tags = {**rec["tags"], **relabelled(rec), RESTORED_TAG: where, ARCHIVED_ID_TAG: rec["run_id"]}
    run = client.create_run(exp_id, start_time=rec["start_time"], tags=tags)
    rid = run.info.run_id
    try:
        # log_batch splits into MLflow's per-request limits itself
        client.log_batch(rid, params=[Param(k, v) for k, v in rec["params"].items()],
                         metrics=[Metric(k, float(v), int(ts), int(s)) for k, h in rec["metrics"].items()
                                  for s, v, ts in zip(h["step"], h["value"], h["timestamp"], strict=True)])
        if (folder / "config.yaml").is_file():  # its paths made relative, as the params'
            client.log_text(rid, _portable_yaml((folder / "config.yaml").read_text(), old), "config.yaml")
        if (folder / "traces").is_dir():  # what save copied (its temporary files are run.json's, beside)
            client.log_artifacts(rid, str(folder / "traces"), "traces")
    except BaseException:
        client.delete_run(rid)  # a half-restored run must not pass for the archived one
        raise
    client.set_terminated(rid, status="FINISHED", end_time=rec["end_time"])
    return rid


def target_experiment(rec: dict[str, Any]) -> str:
    """The experiment an archived run is restored into: its system's
    (:func:`system_experiment`) of the experiment it was made for."""
    env = rec["tags"].get("gne.env")
    return system_experiment(rec["experiment"], env) if env else rec["experiment"]


def restore(uri: Optional[str], root: Optional[Path] = None,
            progress: Optional[Callable[[str], None]] = None) -> int:
    """Import every archived run whose config hash has no FINISHED run in the store (the
    store's own runs win, in its system's experiment or the one it was made for) and whose
    config.yaml still hashes to its folder's name (:func:`gne.store.rehash.stale`; else one
    line on stderr names the folder); returns how many were imported. The experiments are
    made in name order (``gne/acrobot`` before ``gne/cartpole``), so a fresh store numbers
    them alike everywhere. ``progress`` (e.g. ``print``) gets a line every
    :data:`PROGRESS_EVERY` runs restored."""
    root = root or default_dir()
    if not root.is_dir():
        return 0
    uri = resolve_uri(uri)
    client = store_client(uri)
    n, t0 = 0, time.perf_counter()
    with _locked(root):
        todo = []
        for rec in archived(root):
            chash = rec["tags"].get(HASH_TAG)
            if not chash:
                continue
            target = target_experiment(rec)
            # (None, None) where no such experiment
            if any(previous_runs(uri, name, chash)[0] is not None
                   for name in dict.fromkeys([target, rec["experiment"]])):
                continue
            todo.append((target, rec))
        if todo:
            with Rehasher() as rehash:
                why = {id(rec): stale(rehash, rec) for _, rec in todo}
            for _, rec in todo:
                if why[id(rec)]:
                    print(f"archive: skipping {rec['folder']}: {why[id(rec)]}", file=sys.stderr)
            todo = [(t, rec) for t, rec in todo if not why[id(rec)]]
        experiments: dict[str, str] = {}  # name -> id, each checked and made once
        for target in sorted({t for t, _ in todo}):
            experiments[target] = prepare_store(uri, target)
        for target, rec in todo:
            if env := rec["tags"].get("gne.env"):
                describe_experiment(client, experiments[target], env)
            restore_run(client, experiments[target], rec)
            n += 1
            if progress is not None and (n % PROGRESS_EVERY == 0 or n == len(todo)):
                progress(f"  restored {n} of {len(todo)} run(s) ({time.perf_counter() - t0:.0f} s)")
    return n


# -- rewriting old records ------------------------------------------------------------------
def make_portable(root: Optional[Path] = None) -> tuple[int, int]:
    """Rewrite every record archived before portable values existed as :func:`save_run`
    writes one now: run.json as :func:`translated` makes it (paths relative to the project
    root, ``gne.label`` / ``gne.overrides`` / the run name where it has none) and config.yaml's
    paths relative. Neither the config hash (tracking is outside it), the metrics nor a label
    a record has change, so a record restores as it did; a record already portable is not
    touched (a second pass changes nothing). Each file is replaced atomically, under the
    archive's lock.

    Args:
        root: the archive (default experiments/runs).

    Returns:
        (records changed, records read); an unreadable record is named on stderr and left.
    """
    root = root or default_dir()
    if not root.is_dir():
        return 0, 0
    changed = 0
    with _locked(root):
        recs = archived(root)
        for rec in recs:
            folder: Path = rec.pop("folder")
            old = _old_root(rec, root)  # read off run.json, so run.json is written last
            done = False
            yaml_file = folder / "config.yaml"
            if yaml_file.is_file() and (text := yaml_file.read_text()) != (new := _portable_yaml(text, old)):
                _write_atomic(yaml_file, new)
                done = True
            if (rewritten := translated(rec, root)) != rec:
                _write_atomic(folder / RUN_FILE, _dumps(rewritten))
                done = True
            changed += done
    return changed, len(recs)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m gne.store.archive save|restore|portable``; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m gne.store.archive", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=("save", "restore", "portable"))
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: sqlite mlflow.db at the project root)")
    p.add_argument("--experiment", default=BASE_EXPERIMENT,
                   help="save: the experiment, with its per-system ones E/<system> (default gne)")
    p.add_argument("--filter", default="", help="save: an MLflow filter on the runs (default: all FINISHED)")
    p.add_argument("--dir", type=Path, default=None, help="the archive (default experiments/runs)")
    a = p.parse_args(argv)
    root = a.dir or default_dir()
    if a.action == "portable":
        changed, read = make_portable(root)
        print(f"rewrote {changed} of {read} record(s) in {root} without absolute paths")
        return 0
    uri = resolve_uri(a.uri)
    if a.action == "restore":
        print(f"restored {restore(uri, root, print)} run(s) from {root} into {uri}")
        return 0
    mlflow.set_tracking_uri(uri)
    names = [e.name for e in store_client(uri).search_experiments()
             if e.name == a.experiment or e.name.startswith(a.experiment + "/")]
    found = mlflow.search_runs(experiment_names=names, filter_string=a.filter,
                               output_format="list") if names else []
    done = save(uri, [r.info.run_id for r in found if r.info.status == "FINISHED"], root)
    print(f"saved {len(done)} run(s) to {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
