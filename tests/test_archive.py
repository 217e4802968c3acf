"""The run archive's hygiene: a record is restored only while its config.yaml, read by the
current code, hashes to its folder's name (gne.store.rehash), so a run whose config hash
changed is never reused as a run of another config.

The records are written by hand in the archive's own format (run.json + config.yaml, the
config composed by Hydra as gne.run composes it); restoring goes into a real sqlite store.
"""
import json
import uuid
from pathlib import Path
from typing import Sequence

from omegaconf import OmegaConf

from gne.config import compose, config_hash, flatten, group_hash
from gne.report.plan import describe, plan
from gne.report.spec import Experiment, Row
from gne.store import archive as run_archive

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
