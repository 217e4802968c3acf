"""The run archive's hygiene: a record is restored only while its config.yaml, read by the
current code, hashes to its folder's name (gne.store.rehash), so a run whose config hash
changed is never reused as a run of another config; and the records name no machine's
folders (``python -m gne.store.archive portable`` rewrites the old ones that did).

The records are written by hand in the archive's own format (run.json + config.yaml, the
config composed by Hydra as gne.run composes it); restoring goes into a real sqlite store.
"""
import json
import re
import uuid
from pathlib import Path
from typing import Any, Sequence

import pytest
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from gne.config import compose, config_hash, flatten, group_hash
from gne.report.plan import describe, plan
from gne.report.spec import Experiment, Row
from gne.store import archive as run_archive
from gne.store.location import project_root
from gne.store.rehash import Rehasher, stale

SMOKE = ("env=acrobot", "budget=smoke")  # N = 3, T = 40
MR = [0.2, 0.9, 1.4, 1.6]  # mean_reward per episode τ = 0..3


def synthetic_record(archive: Path, overrides: Sequence[str], seed: int, mr: Sequence[float],
                     agent: str = "RSActor(n=16,L=4)") -> Path:
    """One FINISHED run as ``experiments/runs/<config hash>/`` keeps it: the config gne.run
    would compose for ``overrides`` + ``seed``, its ``mean_reward`` history ``mr`` (N+1
    values) and ten seconds per episode; returns its folder."""
    words = [*overrides, f"seed={seed}"]
    cfg = compose(*words)
    chash = config_hash(cfg)
    folder = archive / chash
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(cfg)))
    t0 = 1_700_000_000_000 + 1000 * seed
    steps = list(range(len(mr)))
    rec = {
        "format": run_archive.FORMAT, "run_id": uuid.uuid4().hex, "experiment": "gne",
        "status": "FINISHED", "start_time": t0, "end_time": t0 + 10_000 * len(mr),
        "params": {k: str(v) for k, v in flatten(cfg).items()},
        "tags": {"gne.env": cfg.env.name, "gne.agent": agent, "gne.seed": str(seed),
                 "gne.config_hash": chash, "gne.group": group_hash(cfg),
                 "mlflow.source.name": "python -m gne.run " + " ".join(words)},
        "metrics": {
            "mean_reward": {"step": steps, "value": list(mr), "timestamp": [t0 + s for s in steps]},
            "episode_seconds": {"step": steps, "value": [10.0] * len(mr), "timestamp": [t0 + s for s in steps]},
        },
    }
    (folder / run_archive.RUN_FILE).write_text(json.dumps(rec))
    return folder


def test_a_record_whose_config_hash_changed_is_not_restored(store, tmp_path, capsys):
    """Restore skips, one stderr line each naming the folder, a record whose config.yaml no
    longer hashes to its folder: values that are another config, a knob the code does not
    have, a folder renamed, no config.yaml. The plan then runs that seed instead of reusing it."""
    archive = tmp_path / "runs"
    good = synthetic_record(archive, SMOKE, 0, MR)
    bent = synthetic_record(archive, SMOKE, 1, MR)  # as if its hash now meant another config
    (bent / "config.yaml").write_text((bent / "config.yaml").read_text().replace("  L: 4\n", "  L: 5\n"))
    dropped = synthetic_record(archive, SMOKE, 2, MR)  # a knob this code does not have
    text = (dropped / "config.yaml").read_text()
    (dropped / "config.yaml").write_text(text.replace("budget:\n", "budget:\n  no_such_knob: 1\n"))
    renamed = synthetic_record(archive, SMOKE, 3, MR)
    renamed = renamed.rename(archive / "0123456789abcdef")
    bare = synthetic_record(archive, SMOKE, 4, MR)
    (bare / "config.yaml").unlink()

    assert run_archive.restore(store, archive) == 1
    skipped = [line for line in capsys.readouterr().err.splitlines() if line.startswith("archive: skipping")]
    assert len(skipped) == 4, skipped
    why = {Path(line.split(": ")[1].removeprefix("skipping ")).name: line for line in skipped}
    assert set(why) == {bent.name, dropped.name, renamed.name, bare.name}
    now = config_hash(compose(*SMOKE, "seed=1", "budget.L=5"))  # what its values are now
    assert f"its config.yaml hashes to {now} with this code" in why[bent.name]
    assert "does not hash with this code (ConfigKeyError" in why[dropped.name] and "no_such_knob" in why[dropped.name]
    assert "is not its folder's name" in why[renamed.name]
    assert "FileNotFoundError: no config.yaml" in why[bare.name]
    assert good.is_dir() and bent.is_dir() and bare.is_dir()  # left where they are

    exp = Experiment("t", "archive hygiene", rows=[Row("RSActor(n=16,L=4)", ("budget=smoke",))], seeds=(0, 1))
    (rp,) = plan(exp, store, "gne", check_actor=False)
    assert describe(rp) == "reuse 1 / run 1 (seed new 1)"  # seed 1's record is not reused
    assert run_archive.restore(store, archive) == 0  # the skipped ones stay skipped


def restored_runs(uri: str) -> dict[str, dict[str, Any]]:
    """Every run of a store by its archived id: experiment, status, times, params, tags,
    metric histories and config.yaml."""
    client = MlflowClient(tracking_uri=uri)
    out = {}
    for exp in client.search_experiments():
        for run in client.search_runs([exp.experiment_id]):
            rid = run.info.run_id
            out[run.data.tags[run_archive.ARCHIVED_ID_TAG]] = {
                "experiment": exp.name, "status": run.info.status,
                "times": (run.info.start_time, run.info.end_time),
                "params": run.data.params, "tags": run.data.tags,
                "metrics": {k: [(m.step, m.value, m.timestamp) for m in client.get_metric_history(rid, k)]
                            for k in run.data.metrics},
                "config": Path(client.download_artifacts(rid, "config.yaml")).read_text(),
            }
    return out


@pytest.mark.parametrize("old_root", ["project", "/srv/elsewhere/gne"])
def test_old_records_are_rewritten_without_absolute_paths(new_store, tmp_path, old_root):
    """A record archived before portable values existed (absolute paths in tracking.uri and
    tracking.archive, config.yaml, the command tags and gne.sweep; no gne.label), made under
    this checkout or another machine's: ``portable`` rewrites it to name no root, its config
    hash is unchanged, it restores as the same run as before, and a second pass changes nothing."""
    root = str(project_root()) if old_root == "project" else old_root
    archive = tmp_path / "runs"
    where = (f"tracking.uri=sqlite:///{root}/mlflow.db", f"tracking.archive={root}/experiments/runs")
    folder = synthetic_record(archive, (*SMOKE, *where), 0, MR)
    rec = json.loads((folder / run_archive.RUN_FILE).read_text())
    rec["tags"].update({"gne.sweep": f"{root}/multirun/report/2026-12-17_04-15-42/table6-06",
                        "gne.resumed.by": rec["tags"]["mlflow.source.name"]})
    (folder / run_archive.RUN_FILE).write_text(json.dumps(rec))
    assert root + "/" in (folder / "config.yaml").read_text()
    before = new_store("before.db")
    assert run_archive.restore(before, archive) == 1

    assert run_archive.make_portable(archive) == (1, 1)
    for name in (run_archive.RUN_FILE, "config.yaml"):
        assert root not in (folder / name).read_text(), name
    new = json.loads((folder / run_archive.RUN_FILE).read_text())
    assert new["params"]["tracking.uri"] == "sqlite:///mlflow.db"
    assert new["params"]["tracking.archive"] == "experiments/runs"
    assert new["tags"]["gne.sweep"] == "multirun/report/2026-12-17_04-15-42/table6-06"
    assert "tracking.uri=sqlite:///mlflow.db tracking.archive=experiments/runs" in new["tags"]["mlflow.source.name"]
    assert new["metrics"] == rec["metrics"] and new["tags"]["gne.label"] == "RSActor(n=16,L=4) [budget=smoke]"
    assert "  uri: sqlite:///mlflow.db\n" in (folder / "config.yaml").read_text()
    with Rehasher() as rehash:  # the hash is the folder's name still
        assert stale(rehash, {**new, "folder": folder}) is None

    after = new_store("after.db")
    assert run_archive.restore(after, archive) == 1
    assert restored_runs(after) == restored_runs(before)
    files = {p: p.read_bytes() for p in folder.rglob("*")}
    assert run_archive.make_portable(archive) == (0, 1)  # idempotent
    assert {p: p.read_bytes() for p in folder.rglob("*")} == files


@pytest.mark.parametrize("guide, recorded, fresh", [
    ("sac", {"backend": "sb3", "xla_threads": 0}, True),  # as the one SAC schema recorded LeanSAC
    ("sac_sbx", {"fused_adam": False}, True),  # ... and SBX
    ("sac", {"backend": "sbx", "xla_threads": 0}, False),  # SBX's run under LeanSAC's command
    ("sac_sbx", {"fused_adam": True}, False),
])
def test_a_retired_key_is_dropped_at_its_value_only(tmp_path, guide, recorded, fresh):
    """A record of the SAC guide's single schema (gne.config.BrickConfig.RETIRED): a key that
    schema had at the value its runs meant is left out when the record is rehashed; at another
    value it stays, and the record cannot be vouched for."""
    folder = synthetic_record(tmp_path / "runs", ("env=cartpole", "budget=smoke", f"guide={guide}",
                                                  "explorer=heating", "value=bootstrap"), 0, MR)
    cfg = OmegaConf.load(folder / "config.yaml")
    for k, v in recorded.items():
        cfg.guide[k] = v
    (folder / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    rec = {**json.loads((folder / run_archive.RUN_FILE).read_text()), "folder": folder}
    with Rehasher() as rehash:
        why = stale(rehash, rec)
    assert (why is None) == fresh, why


# an absolute path under /tmp or /root, alone or inside a value (a URI, a command line)
FOREIGN = re.compile(r"(?<![\w.-])/(tmp|root)/")


def test_committed_records_hold_no_machine_path():
    """No run.json or config.yaml under experiments/runs names this checkout's root, /tmp or
    /root (run ``python -m gne.store.archive portable`` on records that do)."""
    runs = run_archive.default_dir()
    base = str(project_root())
    files = sorted(runs.glob(f"*/{run_archive.RUN_FILE}")) + sorted(runs.glob("*/config.yaml"))
    assert files, f"no records under {runs}"
    bad = [f"{p.relative_to(runs)}: {m.group(0) if (m := FOREIGN.search(t)) else base}"
           for p in files if base in (t := p.read_text()) or FOREIGN.search(t)]
    assert not bad, f"{len(bad)} archived file(s) hold absolute paths: {bad[:5]}"


def test_a_fresh_sqlite_store_is_made_under_the_schema_lock(tmp_path):
    """Two report processes opening one fresh store at once raced on MLflow's migrations
    ("duplicate column name: step"): building a client waits for the schema lock."""
    import threading

    from gne.store.location import _schema_lock, store_client

    store_client(f"sqlite:///{tmp_path / 'warm.db'}")  # MLflow's store modules imported: a start is quick
    uri = f"sqlite:///{tmp_path / 'fresh.db'}"
    made: list[Any] = []
    with _schema_lock(uri):
        t = threading.Thread(target=lambda: made.append(store_client(uri)))
        t.start()
        t.join(1.0)
        assert t.is_alive() and not made and not (tmp_path / "fresh.db").exists()
    t.join(120)
    assert made and made[0].get_experiment_by_name("Default") is not None
