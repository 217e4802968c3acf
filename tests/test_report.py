"""Reports over a real temporary MLflow store: pooling, reuse planning, rendering.

Runs are written with MlflowClient (tags + a ``mean_reward`` history chosen by hand) or by
one real smoke run of ``gne.run``; nothing is mocked.
"""
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient

from gne.config import compose, config_hash
from gne.report import __main__ as report_cli
from gne.report import make as make_cli
from gne.report.aggregate import fmt_pm, pool
from gne.report.collect import collect, selected_param_series, status
from gne.report.execute import command, hydra_value
from gne.report.group import group_runs
from gne.report.make import make, selected_rows
from gne.report.plan import Composer, RowPlan, SeedPlan, describe, plan
from gne.report.read import search
from gne.report.spec import Experiment, Ref, Row, available, load_experiment
from gne.report.table import TableRow, dataframe, markdown
from gne.report.write import FIGURES, figure, outputs_prefix, store_label
from gne.store import prepare_store, project_root
from tests.helpers import REPO

Z90 = 1.6448536269514722
EXP = "rep"

# N = 10, T = 200, r̄ = 1.8: MAR = mean of τ = 6..10; MRCP = 200·τ*, τ* the first centre
# τ in 2..8 of a 5-episode window whose mean exceeds 1.8.
MR0 = [0.1, 0.5, 1.0, 1.5, 2.0, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5]  # MAR 2.5; window at τ=4: 1.9 -> 800
MR1 = [0.1, 0.1, 0.1, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.2]  # MAR 2.04; τ=4: 1.62, τ=5: 2.0 -> 1000
MR2 = [0.1, 0.2, 0.3, 1.9, 1.9, 1.9, 1.9, 1.9, 1.9, 3.0, 1.9]  # MAR 2.12; τ=5: 1.9 -> 1000
NEVER = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]  # MAR 0.9; never > 1.8


def log_run(client, exp_id, agent, seed, mr, *, status="FINISHED", n=100, K=1, env="acrobot",
            chash=None, first_values=None):
    """A gne-like run: tags, flattened-config params, mean_reward per step τ."""
    tags = {"gne.env": env, "gne.agent": agent, "gne.seed": str(seed),
            "gne.config_hash": chash or f"{agent}-{n}-{K}-{seed}-{status}"}
    run = client.create_run(exp_id, tags=tags)
    rid = run.info.run_id
    params = {"budget.N": len(mr) - 1, "budget.T": 200, "budget.n": n, "budget.L": 10,
              "env.rbar": 1.8, "env.name": env, "model.K": K, "seed": seed,
              "tracking.uri": "whatever", "threads": 1}
    client.log_batch(rid, params=[Param(k, str(v)) for k, v in params.items()])
    ts = int(time.time() * 1000)
    if first_values:  # values an interrupted attempt logged before a resume overwrote them
        client.log_batch(rid, metrics=[Metric("mean_reward", v, ts, s) for s, v in first_values.items()])
    client.log_batch(rid, metrics=[Metric("mean_reward", v, ts + 1, s) for s, v in enumerate(mr)])
    client.set_terminated(rid, status=status)
    return rid


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    """One store for the read-only tests (creating an sqlite store takes seconds)."""
    store = f"sqlite:///{tmp_path_factory.mktemp('filled') / 'mlflow.db'}"
    exp_id = prepare_store(store, EXP)
    client = MlflowClient(tracking_uri=store)
    log_run(client, exp_id, "A", 0, MR0)
    log_run(client, exp_id, "A", 1, MR1)
    log_run(client, exp_id, "A", 2, MR2, first_values={9: 0.0, 10: 0.0})  # resumed: last per step
    log_run(client, exp_id, "A", 3, NEVER, status="FAILED")  # not counted by default
    log_run(client, exp_id, "A", 0, NEVER, n=50)  # another budget: its own row
    log_run(client, exp_id, "B", 0, NEVER)  # one seed, never reaches r̄
    log_run(client, exp_id, "C", 0, MR0, K=1)  # same name and budget, different model:
    log_run(client, exp_id, "C", 0, MR1, K=2)  # two rows, never pooled
    return store


def by_label(rows):
    return {(r.label, r.budget["n"]): r for r in rows}


def test_pooling_over_seeds_from_a_real_store(filled):
    rows = by_label(group_runs(search(filled, [EXP]), filled))
    a = rows[("A", 100)]
    assert a.pooled.seeds == [0, 1, 2]  # the FAILED seed 3 is not counted
    assert a.pooled.mar == pytest.approx([2.5, 2.04, 2.12])
    assert a.pooled.mrcp == [800.0, 1000.0, 1000.0]
    mar, mar_ci = a.pooled.mar_mean_ci
    assert mar == pytest.approx(2.22)
    # s = sqrt((0.28² + 0.18² + 0.10²) / 2) = 0.245764; CI = 1.645·s/√3
    assert mar_ci == pytest.approx(Z90 * 0.2457641 / math.sqrt(3), rel=1e-5)
    assert mar_ci == pytest.approx(0.23339, abs=1e-4)
    mrcp, mrcp_ci = a.pooled.mrcp_mean_ci
    assert mrcp == pytest.approx(2800 / 3)
    assert mrcp_ci == pytest.approx(Z90 * 115.470054 / math.sqrt(3), rel=1e-6)  # ≈ 109.66

    # different budget and different config are separate rows, not pooled
    assert rows[("A", 50)].pooled.seeds == [0]
    c1, c2 = rows[("C [model.K=1]", 100)], rows[("C [model.K=2]", 100)]
    assert c1.pooled.mar == [2.5] and c2.pooled.mar == pytest.approx([2.04])
    assert len(rows) == 5

    b = rows[("B", 100)]
    assert b.pooled.mar == pytest.approx([0.9]) and b.pooled.mrcp == [math.inf]
    md = markdown(list(rows.values()))
    assert "| A | 2.220 ± 0.233 | 933 ± 110 | 3 |" in md
    assert "| B | 0.900 ± – | inf | 1 |" in md  # single seed: CI –; never reached: inf


def test_unfinished_runs_only_on_request(filled):
    rows = by_label(group_runs(search(filled, [EXP], include_unfinished=True), filled))
    assert rows[("A", 100)].pooled.seeds == [0, 1, 2, 3]
    a = rows[("A", 100)]
    assert a.pooled.reached == 3 and a.pooled.mrcp_mean_ci == (math.inf, math.inf)
    assert "inf (3/4 reached)" in markdown([a])


def test_report_cli_writes_markdown_csv_and_curves(filled, tmp_path, capsys):
    prefix = tmp_path / "out" / "acro"
    png = tmp_path / "out" / "curves.png"
    rc = report_cli.main(["--uri", filled, "--experiment", EXP, "--out", str(prefix),
                          "--curves", str(png), "--filter", "tags.`gne.agent` = 'A'"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "2.220 ± 0.233" in printed
    md = (tmp_path / "out" / "acro.md").read_text()
    assert "MRCP(1.8) ↓" in md and "| A | 2.220 ± 0.233 | 933 ± 110 | 3 |" in md
    import pandas as pd
    csv = pd.read_csv(tmp_path / "out" / "acro.csv")
    assert set(csv["n"]) == {50, 100}
    assert csv.loc[csv["n"] == 100, "mar"].item() == pytest.approx(2.22)
    assert png.stat().st_size > 1000
    assert report_cli.main(["--uri", filled, "--experiment", "nope"]) == 1


def test_formatting():
    assert fmt_pm(2.1134, 0.0199, "mar") == "2.113 ± 0.020"
    assert fmt_pm(2.1134, math.nan, "mar") == "2.113 ± –"
    assert fmt_pm(4140.0, 720.0, "mrcp") == "4140 ± 720"
    assert fmt_pm(1.58e6, 0.2e6, "mrcp") == "1.58M ± 0.20M"
    assert fmt_pm(math.inf, math.inf, "mrcp") == "inf"
    assert fmt_pm(2400.0, None, "mrcp") == "2400 ± –"


def test_table_renders_odd_rows():
    rows = [
        TableRow("acrobot", "one seed", pool([MR0], [0], 1.8, 200), rbar=1.8,
                 budget={"N": 10, "T": 200, "n": 100, "L": 10}),
        TableRow("acrobot", "never", pool([NEVER, NEVER], [0, 1], 1.8, 200), rbar=1.8),
        TableRow("acrobot", "random only", pool([[0.1]], [0], 1.8, 200), rbar=1.8),
        TableRow("cartpole", "missing", status="unavailable: no SAC"),
    ]
    md = markdown(rows, "t")
    assert "| one seed | 2.500 ± – | 800 ± – | 1 |" in md
    assert "| never | 0.900 ± 0.000 | inf | 2 |" in md
    assert "| random only | – | – | 0 |" in md and "unavailable: no SAC" in md
    assert "### cartpole" in md and "MRCP(r̄) ↓" in md
    df = dataframe(rows)
    assert math.isinf(df.loc[1, "mrcp"]) and df.loc[0, "N"] == 10


def test_table_says_how_it_scored():
    """A table of oracle rows (every episode after τ = 0 a test episode) defines MAR as their
    mean; a table of learning rows, as the last ⌊N/2⌋ episodes' (a row not run is neither)."""
    learned = TableRow("acrobot", "learned", pool([MR0], [0], 1.8, 200), rbar=1.8)
    oracle = TableRow("acrobot", "oracle", pool([[0.1, 1.0, 2.0, 3.0]], [0], None, 200, test_episodes=True))
    not_run = TableRow("acrobot", "gpu", status="not run (needs GPU)")
    md = markdown([oracle, not_run])
    assert "| oracle | 2.000 ± – |" in md and "MAR: mean reward of the test episodes" in md
    assert "⌊N/2⌋" not in md
    for rows in ([learned, oracle], [learned]):
        assert "MAR: mean reward over the last ⌊N/2⌋ episodes" in markdown(rows)


def test_collect_pools_a_planned_row_as_the_report_cli_does(filled):
    """gne.report.make's rows come from group_runs too: same seeds, numbers, runs."""
    row = Row("A as the paper names it", ["explorer=random"], paper=Ref(2.0, 0.1, 900, 50))
    seeds = [SeedPlan(s, f"A-100-1-{s}-FINISHED", "reuse") for s in (0, 1, 2)]
    seeds.append(SeedPlan(3, "A-100-1-3-FAILED", "rerun"))  # its only run FAILED
    rp = RowPlan(row, row.all_overrides(), seeds)
    tr = collect(rp, filled, EXP, planned=4)
    (a,) = group_runs(search(filled, [EXP], "tags.`gne.agent` = 'A' and params.`budget.n` = '100'"), filled)
    assert tr.pooled == a.pooled and tr.pooled.seeds == [0, 1, 2]
    assert tr.run_ids == a.run_ids and tr.histories == a.histories
    assert (tr.agent, tr.paper, tr.rbar) == ("A as the paper names it", row.paper, 1.8)
    assert tr.budget == {"N": 10, "T": 200, "n": 100, "L": 10}
    assert tr.status == "1 seed(s) missing"
    assert "| A as the paper names it | 2.220 ± 0.233 | 933 ± 110 | 3 | 2.000 ± 0.100 | 900 ± 50 |" in markdown([tr])
    assert collect(rp, filled, EXP, planned=4, dry_run=True).status == "dry run: 1 seed(s) to run"
    rp.failed = "ValueError: boom"
    assert status(rp, 3, 4, dry_run=False) == "failed: ValueError: boom"
    rp.selected = False
    assert status(rp, 3, 4, dry_run=False) == "1 seed(s) missing (row not selected)"
    rp.seeds[3].action = "resume"  # a KILLED run of seed 3 is in the store
    assert status(rp, 3, 4, dry_run=False) == "1 seed(s) missing (row not selected; seed 3 resumable)"
    none = collect(RowPlan(row, [], [SeedPlan(0, "no-such-hash", "new")]), filled, EXP, planned=1)
    assert none.pooled.m == 0 and none.status == "1 seed(s) missing"
    ghost = collect(RowPlan(row, [], unavailable="no SAC"), filled, EXP, planned=1)
    assert ghost.status == "unavailable: no SAC" and ghost.rbar == 1.8  # the paper's r̄ for acrobot


def test_figure_kinds_dispatch_through_the_registry(tmp_path, capsys):
    assert set(FIGURES) == {"table", "curves", "grid", "selected_param", "frontier"}
    assert FIGURES["table"] is None
    rows = [TableRow("acrobot", f"RS(n={n},L={L})", pool([MR0, MR1], [0, 1], 1.8, 200), rbar=1.8,
                     budget={"N": 10, "T": 200, "n": n, "L": L}, histories={0: MR0, 1: MR1},
                     wall_min=[n / 10 + L, n / 10 + L + 1], paper=Ref(2.0, 0.1, 100, 10))
            for n in (10, 100) for L in (1, 5)]
    for kind in ("curves", "grid", "frontier"):
        figure(Experiment("e", "t", rows=[], kind=kind), rows, tmp_path / kind, "unused", kind)
        assert (tmp_path / f"{kind}.png").stat().st_size > 1000
    # the frontier against a given cost (the guide's budget), only the rows that have one
    x = {rows[0].label: 1e4, rows[1].label: 4e4}
    figure(Experiment("e", "t", rows=[], kind="frontier", options={"x": x, "xlabel": "steps"}),
           rows, tmp_path / "budget", "unused", "t")
    assert (tmp_path / "budget.png").stat().st_size > 1000
    import matplotlib.image

    from gne.report import plots

    # where every point has CPU minutes, a second panel against them: a wider figure
    timed = [dataclasses.replace(r, cpu_min=[r.wall_min[0] / 2]) for r in rows]
    plots.frontier(timed, tmp_path / "cpu.png", x=x)
    plots.frontier(rows, tmp_path / "one.png", x=x)
    width = {k: matplotlib.image.imread(tmp_path / f"{k}.png").shape[1] for k in ("cpu", "one")}
    assert width["cpu"] > 1.5 * width["one"]
    assert plots.frontier(rows, tmp_path / "none.png", x={"no such row": 1.0}) is None
    figure(Experiment("e", "t", rows=[]), rows, tmp_path / "table", "unused", "t")
    assert not (tmp_path / "table.png").exists()
    empty = TableRow("acrobot", "nothing yet")
    figure(Experiment("e", "t", rows=[], kind="curves"), [empty], tmp_path / "none", "unused", "t")
    assert "e: nothing to plot yet" in capsys.readouterr().out
    # an unknown kind is refused before anything is planned or run
    with pytest.raises(SystemExit, match="kinds: table, curves, grid, frontier, selected_param"):
        make(Experiment("e", "t", rows=[Row("x")], kind="histogram"), f"sqlite:///{tmp_path / 'm.db'}")


def test_make_cli_arguments(capsys):
    a = make_cli.parse_args(["table1", "--seeds", "range(3)", "--rows", "RSActor(n=100,L=10);MBPO",
                             "--set", "budget=smoke", "--set", "threads=2", "--jobs", "2", "--dry-run"])
    assert a.names == ["table1"] and a.seeds == [0, 1, 2] and a.extra == ["budget=smoke", "threads=2"]
    assert a.jobs == 2 and a.dry_run and not a.quick and a.rows == "RSActor(n=100,L=10);MBPO"
    assert make_cli.parse_args(["fig6", "--seeds", "0-4"]).seeds == [0, 1, 2, 3, 4]
    # --rows: an exact label selects that row alone, a part of one every row containing it
    t6 = load_experiment("table6")
    assert selected_rows(t6, ["DQN(n=100,L=10)-EpsGreedyExplore"]) == {"DQN(n=100,L=10)-EpsGreedyExplore"}
    assert len(selected_rows(t6, ["EpsGreedyExplore"])) == 10
    assert selected_rows(t6, ["ε=0.4)", "RSActor"]) == {"DQN(n=100,L=10)-EpsGreedyExplore(ε=0.4)",
                                                       "RSActor(n=100,L=10)"}
    with pytest.raises(SystemExit, match="no row of table6 matches nope"):
        selected_rows(t6, ["nope"])
    for bad in (["table1", "--seeds", "4-2"], ["table1", "--jobs", "0"], ["table1", "--threads", "0"], []):
        with pytest.raises(SystemExit):
            make_cli.parse_args(bad)
    capsys.readouterr()
    assert make_cli.main(["--list"]) == 0
    listed = capsys.readouterr().out
    assert "table1: Table 1" in listed and "RSActor(n=100K,L=20) [GPU]" in listed
    with pytest.raises(SystemExit, match="--out takes one experiment"):
        make_cli.main(["figures", "--out", "x"])


# -- the runner -------------------------------------------------------------------------------
def smoke_row(label="RS", *extra, **kw):
    return Row(label, ["budget=smoke", *extra], **kw)


@REPO
def test_plan_reuses_finished_runs_and_reruns_the_rest(make_cfg, store, tmp_path, capsys):
    from gne.run import run

    run(make_cfg("budget=smoke", "seed=0", f"tracking.uri={store}", f"tracking.experiment={EXP}"))
    exp = Experiment("t", "test table", rows=[
        smoke_row(),
        smoke_row("ghost", "explorer=nonexistent"),
        smoke_row("big", "budget.n=100000", "budget.L=20", gpu=True, footnote="what its steps mean"),
    ], seeds=(0, 1, 2, 3))
    client = MlflowClient(tracking_uri=store)
    exp_id = client.get_experiment_by_name(EXP).experiment_id
    with Composer() as c:
        h2 = config_hash(c.config(["env=acrobot", "budget=smoke", "seed=2"]))
        h3 = config_hash(c.config(["env=acrobot", "budget=smoke", "seed=3"]))
    # seed 2: a FAILED run without checkpoint -> rerun; seed 3: KILLED with one -> resume
    log_run(client, exp_id, "x", 2, [0.1], status="FAILED", chash=h2)
    rid3 = log_run(client, exp_id, "x", 3, [0.1], status="KILLED", chash=h3)
    ckpt = tmp_path / "state.pt"
    ckpt.write_bytes(b"not a real checkpoint")
    client.log_artifact(rid3, str(ckpt), "checkpoint")

    rs, ghost, big = plan(exp, store, EXP)
    assert {s.seed: s.action for s in rs.seeds} == {0: "reuse", 1: "new", 2: "rerun", 3: "resume"}
    assert describe(rs) == "reuse 1 / run 3 (seed new 1; resume 3; rerun 2)"
    # seed 3 written by a live process (our parent): never run a second writer, say so
    import os
    import socket

    client.set_tag(rid3, "gne.owner", f"{socket.gethostname()}:{os.getppid()}")
    client.set_tag(rid3, "gne.owner.heartbeat", str(time.time()))
    client.update_run(rid3, status="RUNNING")
    (live, *_) = plan(exp, store, EXP)
    assert live.seeds[3].action == "running" and [s.seed for s in live.to_run] == [1, 2]
    assert describe(live) == "reuse 1 / run 2 (seed new 1; rerun 2; running elsewhere 3)"
    assert status(live, 1, 4, False) == "3 seed(s) missing; seed 3 running"
    client.update_run(rid3, status="KILLED")
    client.set_tag(rid3, "gne.owner.heartbeat", "0")
    assert ghost.unavailable and "explorer/nonexistent" in ghost.unavailable
    assert big.gpu_skipped and "needs GPU" in describe(big)
    assert plan(exp, store, EXP, gpu=True)[2].gpu_skipped is False
    # a heavy row can say what it needs instead of a GPU (Fig. 10's MuJoCo cells: cores)
    import dataclasses

    big.row = dataclasses.replace(big.row, note="heavy: needs cores")
    assert status(big, 0, 4, False) == "not run (heavy: needs cores)"

    # what would be launched for the missing seeds: one multirun, one torch thread per worker
    # unless --threads says more
    cmd = command(rs, store, EXP, jobs=2, sweep_dir=tmp_path / "sweep")
    assert cmd[1:5] == ["-m", "gne.run", "-m", "env=acrobot"]
    assert "hydra/launcher=joblib" in cmd and "hydra.launcher.n_jobs=2" in cmd
    assert "threads=1" in cmd and cmd[-1] == "seed=1,2,3"
    assert "threads=4" in command(rs, store, EXP, jobs=2, sweep_dir=tmp_path / "sweep", threads=4)
    assert not any(a.startswith("tracking.archive=") for a in cmd)
    assert f"tracking.archive={tmp_path / 'runs'}" in command(rs, store, EXP, 2, tmp_path, archive=tmp_path / "runs")
    assert f"tracking.uri={store}" in cmd and f"tracking.experiment={EXP}" in cmd
    # a path Hydra's override grammar would split (spaces, =, commas, quotes) goes quoted and
    # parses back to itself
    parser = OverridesParser.create()
    for path in ["/a b/c=d", "/x/it's,[1]", "~/ε", "/t/a\\b", "/t/end\\", store]:
        assert parser.parse_override(f"tracking.archive={hydra_value(path)}").value() == path
    assert hydra_value(store) == store and hydra_value(tmp_path) == str(tmp_path)

    # dry run: nothing is launched, the table renders (one reused seed: CI –, N=3: MRCP inf)
    rows = make(exp, store, EXP, dry_run=True, out=str(tmp_path / "res" / "t"))
    md = (tmp_path / "res" / "t.md").read_text()
    assert rows[0].pooled.seeds == [0] and "dry run: 3 seed(s) to run" in rows[0].status
    assert "| RS |" in md and " ± – | inf | 1 |" in md
    assert "unavailable: MissingConfigException" in md and "not run (needs GPU)" in md
    assert (tmp_path / "res" / "t.csv").exists()
    assert "- big: what its steps mean" in md  # a row's footnote, under the table
    # ... which speaks of the paper-protocol runs: a quick or custom table has other budgets
    make(exp, store, EXP, dry_run=True, quick=True, out=str(tmp_path / "res" / "q"))
    make(exp, store, EXP, dry_run=True, extra=["budget.N=5"], out=str(tmp_path / "res" / "c"))
    assert all("what its steps mean" not in (tmp_path / "res" / f"{q}.md").read_text() for q in "qc")
    assert f"- run time: 1 run(s) behind this table, {rows[0].wall_min[0]:.1f} min summed" in md
    # without --out a dry run prints the table and leaves the artifact as it was
    artifact = outputs_prefix(exp, False, (), None).with_suffix(".md")
    assert not artifact.exists()
    try:
        make(exp, store, EXP, dry_run=True)
        assert not artifact.exists() and "dry run: nothing written" in capsys.readouterr().out
    finally:
        artifact.unlink(missing_ok=True)
        artifact.with_suffix(".csv").unlink(missing_ok=True)
    # --rows restricts what is run, not what is shown
    rows = make(exp, store, EXP, dry_run=True, only=["big"], out=str(tmp_path / "res" / "sel"))
    assert rows[0].status == "3 seed(s) missing (row not selected; seed 3 resumable)" and len(rows) == 3
    # only seed 0 asked: everything reused
    assert describe(plan(exp, store, EXP, seeds=[0])[0]) == "reuse 1 / run 0"


def test_committed_notes_name_no_absolute_store_path(tmp_path):
    from gne.store import project_root, resolve_uri

    assert store_label(resolve_uri(None)) == "the project's store mlflow.db"
    inside = f"sqlite:///{project_root() / 'experiments' / 'm.db'}"
    assert store_label(inside) == "store sqlite:///experiments/m.db"
    outside = store_label(f"sqlite:///{tmp_path / 'm.db'}")
    assert outside == "a sqlite store m.db outside the project" and str(tmp_path) not in outside
    assert store_label("http://gne:secret@127.0.0.1:5050") == "store http://gne:***@127.0.0.1:5050"


@REPO
def test_rows_that_fail_are_reported_and_the_table_still_renders(store, tmp_path):
    exp = Experiment("t", "failing", seeds=(0,), rows=[
        # composes, but the job dies in gne.run (the probe is off, so it is launched)
        smoke_row("launched", "budget.N=1", "env.reward=gne.systems.acrobot:nope"),
        # does not validate: reported, never launched
        smoke_row("invalid", "model.hidden=[0]"),
    ])
    launched, invalid = make(exp, store, EXP, out=str(tmp_path / "f"), check_actor=False)
    assert launched.status.startswith("failed: ") and "nope" in launched.status
    assert invalid.status.startswith("unavailable: ConfigError: model.hidden")
    md = (tmp_path / "f.md").read_text()
    assert "| launched |" in md and "| invalid |" in md


def test_the_agent_preset_is_the_levers_rows_and_its_table1_rows_are_table1s(store):
    """preset=agent composes to the levers rows' configs (their archived seeds are the agent's),
    and the agent table's Table 1 rows keep Table 1's pins."""
    def hashes(name):
        return {p.row.label: config_hash(p.config)
                for p in plan(load_experiment(name), store, EXP, seeds=[0], check_actor=False)
                if p.config is not None}

    ha, hl, h1 = hashes("agent"), hashes("levers"), hashes("table1")
    assert ha["gne's agent, DQN(n=100,L=10)-G&E"] == hl["DQN(n=100,L=10)-G&E, fast fit + compiled rollout"]
    assert ha["gne's agent, SAC(n=500,L=20)-G&E"] == hl["SAC(n=500,L=20)-G&E, fast tanh"]
    for label in ("DQN(n=100,L=10)-Guide&Explore", "SAC(n=500,L=20)-Guide&Explore"):
        assert ha[label] == h1[label] != ha[f"gne's agent, {label.split('-')[0]}-G&E"]
    assert load_experiment("agent").rows[0].seeds == tuple(range(10))


def test_experiment_definitions_compose(store):
    names = available()
    assert {"table1", "table6", "fig6", "fig8", "fig9", "frontier"} <= set(names)
    fr = load_experiment("frontier")  # its real-transitions 40k rows are Table 1's runs
    assert [r.label for r in fr.rows if r.label.endswith("40k")] == [
        "MBPO(DQN) 40k", "DQN(n=100,L=10)-Guide&Explore 40k",
        "MBPO(DQN) + real transitions 40k", "DQN(n=100,L=10)-Guide&Explore + real transitions 40k"]
    from gne.config import config_hash

    def hashes(name):
        return {p.row.label: config_hash(p.config)
                for p in plan(load_experiment(name), store, EXP, seeds=[0], check_actor=False)
                if p.config is not None}

    h1, hf, h6 = hashes("table1"), hashes("frontier"), hashes("table6")
    # the DQN default has the real transitions in its buffer: Table 1's rows are the
    # frontier's real-transitions points, the same as a plain gne.run on the paper's model
    assert hf["MBPO(DQN) + real transitions 40k"] == h1["MBPO(DQN)"] == config_hash(compose(
        "env=acrobot", "model=acrobot", "explorer=none", "seed=0"))
    assert (hf["DQN(n=100,L=10)-Guide&Explore + real transitions 40k"]
            == h1["DQN(n=100,L=10)-Guide&Explore"])
    # the budget points pin them off: the runs stored before the default changed, whose 40k
    # MBPO(DQN) is Table 6's calibrated weak guide (guide=dqn_weak)
    assert h6["DQN"] == hf["MBPO(DQN) 40k"] not in (h1["MBPO(DQN)"], hf["MBPO(DQN) 10k"])
    assert hf["MBPO(DQN) 40k"] == config_hash(compose(
        "env=acrobot", "model=acrobot", "explorer=none", "guide.real_transitions=false", "seed=0"))
    # beyond the paper: its paper rows are Table 1's runs, its ensemble rows compose
    hb = hashes("beyond")
    assert len(hb) == len(load_experiment("beyond").rows)
    for label in ("RSActor(n=100,L=10)", "DQN(n=100,L=10)-Guide&Explore", "SAC(n=500,L=20)-Guide&Explore"):
        assert hb[label] == h1[label]
    assert hb["RSActor(n=100,L=10), ensemble E=3 mean"] != h1["RSActor(n=100,L=10)"]
    # the levers: the paper rows are Table 1's runs, each lever a config of its own
    hl = hashes("levers")
    assert len(hl) == 8 and len(set(hl.values())) == 8
    for label in ("DQN(n=100,L=10)-Guide&Explore", "SAC(n=500,L=20)-Guide&Explore", "MBPO(SAC)"):
        assert hl[label] == h1[label]
    t1 = load_experiment("table1")
    assert t1.quick == ("budget.N=10", "guide.steps_per_episode=2000")
    assert next(r for r in t1.rows if r.label == "RSActor(n=100K,L=20)").gpu
    t6 = load_experiment("table6")
    assert len(t6.rows) == 12
    for name in ("table1", "table6"):
        plans = plan(load_experiment(name), store, EXP, seeds=[0], quick=True, check_actor=False)
        rs = next(p for p in plans if p.row.label == "RSActor(n=100,L=10)")
        assert rs.unavailable is None and rs.config.budget.N == 10
        assert [s.action for s in rs.seeds] == ["new"]
    # the budget column holds what the row's agent uses: no n, L for a model-free row, nor
    # where the greedy guide acts alone (MBPO), though the latter's hash keeps them
    t1_plans = {p.row.label: p for p in plan(t1, store, EXP, seeds=[0], check_actor=False)}
    mf = collect(t1_plans["model-free SAC"], store, EXP, planned=1)
    assert mf.budget_str == "N=149, T=1000"
    assert collect(t1_plans["MBPO(SAC)"], store, EXP, planned=1).budget_str == "N=35, T=1000"
    assert (collect(t1_plans["SAC(n=500,L=20)-Guide&Explore"], store, EXP, planned=1).budget_str
            == "N=35, T=1000, n=500, L=20")


def test_selected_epsilon_series_from_traces(store, tmp_path):
    exp_id = prepare_store(store, EXP)
    client = MlflowClient(tracking_uri=store)
    run_ids = {}
    for seed in (0, 1):
        rid = log_run(client, exp_id, "E", seed, [0.1] * 5)
        for tau in (1, 2, 4):
            p = tmp_path / f"s{seed}" / f"episode_{tau:03d}.npz"
            p.parent.mkdir(exist_ok=True)
            eps = np.full(6, 0.1 * tau + seed)  # seeds 0 and 1 differ by 1: mean +0.5
            np.savez(p, obs=np.zeros((7, 2)), actions=np.zeros(6), rewards=np.zeros(6),
                     info_winner=np.zeros(6), info_winner_param=eps)
            client.log_artifact(rid, str(p), "traces")
        run_ids[seed] = rid
    tr = TableRow("acrobot", "E", budget={"N": 4, "T": 6, "n": 100, "L": 10}, run_ids=run_ids)
    series, notes = selected_param_series(tr, store, ["first", "middle", "last"])
    assert not notes
    assert list(series) == ["first epoch τ=1 (2 seeds)", "middle epoch τ=2 (2 seeds)",
                            "last epoch τ=4 (2 seeds)"]
    assert series["last epoch τ=4 (2 seeds)"] == pytest.approx(np.full(6, 0.9))
    exp = Experiment("f8", "fig8", rows=[], kind="selected_param", options={"window": 3})
    figure(exp, [tr], tmp_path / "fig8", store, "fig8")
    assert (tmp_path / "fig8.png").stat().st_size > 1000
    assert (tmp_path / "fig8.series.csv").exists()


def test_table6_u_check_states_what_it_finds():
    from gne.report.aggregate import Pooled

    t6 = load_experiment("table6")
    check = t6.checks[0]
    fixed = [r.label for r in t6.rows if "(ε=" in r.label]  # ε ascending, 9 rows

    def rows(mars, multi):
        out = [TableRow("acrobot", lab, Pooled([0, 1, 2], [m - 0.01, m, m + 0.01], [1.0] * 3))
               for lab, m in zip(fixed, mars, strict=True)]
        out.append(TableRow("acrobot", "DQN(n=100,L=10)-EpsGreedyExplore",
                            Pooled([0, 1, 2], [multi - 0.01, multi, multi + 0.01], [1.0] * 3)))
        return out

    u = check(rows([1.5, 1.7, 1.9, 2.0, 2.1, 2.2, 2.15, 2.1, 2.05], 2.2))
    assert "best interior ε=0.4" in u[0] and "a U: both ends" in u[0]
    assert "is within the CI" in u[1]
    flat = check(rows([2.2, 2.1, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0], 1.5))
    # outside: by how much, at 4 decimals (best 2.1, CI 1.645·0.01/√3 = 0.0095)
    assert "not a U by the CIs: 1 of 2" in flat[0] and "is 0.5905 below the CI" in flat[1]
    assert "is 0.2905 above the CI" in check(rows([1.5, 1.7, 1.9, 2.0, 2.1, 2.2, 2.15, 2.1, 2.05], 2.5))[1]
    assert "needs >= 3 fixed-ε rows" in check([])[0]


def test_cost_columns_are_medians_over_seeds():
    from gne.report.table import finite_median

    assert finite_median([82.0, 64.6]) == pytest.approx(73.3)  # two seeds: their mean, not the larger
    assert finite_median([3.0, float("nan"), 1.0, 2.0]) == 2.0 and finite_median([]) is None
    from gne.report.table import cells

    untimed = TableRow("cartpole", "SAC", wall_min=[61.0], decision_ms=[0.0, 0.0])
    assert cells(untimed, False)["ms/step"] == "–" and cells(untimed, False)["min/seed"] == "61.0"
    assert cells(untimed, False)["CPU min/seed"] == "–"
    assert cells(TableRow("cartpole", "SAC", cpu_min=[40.0, 50.0, float("nan")]), False)["CPU min/seed"] == "45.0"


def test_dry_run_says_how_many_runs_are_left_and_about_how_long():
    from gne.report.make import time_left

    def rp(label, actions, **kw):
        return RowPlan(smoke_row(label), [], [SeedPlan(s, "h", a) for s, a in enumerate(actions)], **kw)

    plans = [rp("timed", ["reuse", "reuse", "new", "resume"]),  # 2 left at its own 20 min
             rp("untimed", ["new", "rerun", "running"]),  # 2 left at the artifact's median 30
             rp("other", ["new"], selected=False), rp("gpu", ["new"], gpu_skipped=True)]
    table = [TableRow("acrobot", "timed", wall_min=[10.0, 30.0]), TableRow("acrobot", "untimed"),
             TableRow("acrobot", "other", wall_min=[50.0]), TableRow("acrobot", "gpu")]
    assert time_left(plans, table) == ("left: 4 run(s), ≈ 1.7 h of one job (rows' median minutes per "
                                       "finished seed; a resume counted whole)")
    assert time_left(plans, table, jobs=2).endswith("; ≈ 0.8 h at --jobs 2")
    assert time_left(plans[1:2], table[1:2]) == "left: 2 run(s) (no finished run to time them by)"
    assert time_left(plans[2:], table[2:]) is None  # nothing selected is left


def test_run_minutes_are_its_episodes_not_the_time_it_lay_stopped(store):
    # a run killed in episode 2 and resumed much later: its minutes are the summed
    # episode_seconds (the resumed episode's last value), not end minus start
    from gne.store import run_cost

    exp_id = prepare_store(store, EXP)
    client = MlflowClient(tracking_uri=store)
    t0 = int(time.time() * 1000)
    rid = client.create_run(exp_id, start_time=t0).info.run_id
    logged = [(0, 60.0, 1), (1, 120.0, 2), (2, 30.0, 3),  # the attempt killed in episode 2 ...
              (2, 90.0, 5), (3, 90.0, 6)]  # ... and the resumed run's episodes 2 and 3
    client.log_batch(rid, metrics=[Metric("episode_seconds", v, t0 + ts, s) for s, v, ts in logged])
    client.log_batch(rid, metrics=[Metric("decision_ms", v, t0 + ts, s) for s, v, ts in [
        (0, 0.0, 1), (1, 2.0, 2), (2, 9.0, 3), (2, 4.0, 5), (3, 6.0, 6)]])  # episode 2 twice
    client.set_terminated(rid, end_time=t0 + 5 * 3600 * 1000)  # five hours later
    client.log_batch(rid, metrics=[Metric("episode_cpu_seconds", v, t0 + ts, s) for s, v, ts in [
        (0, 30.0, 1), (1, 60.0, 2), (2, 15.0, 3), (2, 45.0, 5), (3, 45.0, 6)]])
    minutes, ms, cpu = run_cost(client, client.get_run(rid))
    assert minutes == pytest.approx((60 + 120 + 90 + 90) / 60)
    assert ms == pytest.approx(4.0)  # τ ≥ 1 only, the resumed episode 2's value once
    assert cpu == pytest.approx((30 + 60 + 45 + 45) / 60)  # the resumed episode 2's once
    # a store without episode_seconds: start to end
    old = client.create_run(exp_id, start_time=t0).info.run_id
    client.set_terminated(old, end_time=t0 + 90_000)
    assert run_cost(client, client.get_run(old)).wall_min == pytest.approx(1.5)
    assert math.isnan(run_cost(client, client.get_run(old)).cpu_min)  # not recorded: not guessed


@REPO
@pytest.mark.slow
def test_an_archived_table_outlives_its_store(store, tmp_path, capsys):
    """make saves the runs its table shows to the archive (records, config, first / middle /
    last traces), a run it makes saves itself as it finishes; a new, empty store gets them
    back before planning: the same table, nothing rerun, each run restored once."""
    from gne.store import archive as run_archive

    exp = Experiment("t", "archived", rows=[smoke_row()], seeds=(0, 1))
    runs = tmp_path / "runs"
    make(Experiment("t", "archived", rows=[smoke_row()], seeds=(0,)), store, EXP,
         out=str(tmp_path / "a0"))  # a real smoke run, made without the archive
    assert not runs.exists()
    (first,) = make(exp, store, EXP, out=str(tmp_path / "a"), archive=runs)  # seed 1 runs
    # seed 0 saved by make after the table; seed 1 by the run itself (tracking.archive)
    assert first.pooled.seeds == [0, 1] and "archived 1 run(s)" in capsys.readouterr().out
    # seed 1 went to the system's experiment, named as the UI shows it, no project path stored
    made = MlflowClient(tracking_uri=store).get_run(first.run_ids[1])
    assert MlflowClient(tracking_uri=store).get_experiment(made.info.experiment_id).name == f"{EXP}/acrobot"
    assert made.data.tags["gne.overrides"] == "budget=smoke"
    assert made.data.tags["gne.label"] == "RSActor(n=16,L=4) [budget=smoke]"
    assert made.data.tags["gne.sweep"].startswith("multirun/report/")
    assert not [v for v in {**made.data.tags, **made.data.params}.values() if str(project_root()) in v]
    folders = sorted(p.parent for p in runs.glob("*/run.json"))
    assert len(folders) == 2
    for folder in folders:  # N=3: first τ=1, middle τ=1, last τ=3; no checkpoint
        kept = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
        assert kept == ["config.yaml", "run.json", "traces/episode_001.npz", "traces/episode_003.npz"]
        rec = json.loads((folder / "run.json").read_text())
        assert rec["status"] == "FINISHED" and rec["tags"]["gne.config_hash"] == folder.name
        assert "gne.owner" not in rec["tags"] and len(rec["metrics"]["mean_reward"]["step"]) == 4
    assert run_archive.save(store, list(first.run_ids.values()), runs) == []  # already there
    killed = log_run(MlflowClient(tracking_uri=store), prepare_store(store, EXP), "k", 0, [0.1],
                     status="KILLED")
    assert run_archive.save(store, [killed], runs) == []  # only FINISHED runs are kept
    assert run_archive.restore(store, runs) == 0  # the store's own runs win

    other = f"sqlite:///{tmp_path / 'other.db'}"
    (back,) = make(exp, other, EXP, dry_run=True, out=str(tmp_path / "b"), archive=runs)
    out = capsys.readouterr().out
    assert "restored 2 run(s)" in out and "archived 2 run(s)" not in out  # its own copies: not saved again
    assert {json.loads((f / "run.json").read_text())["run_id"] for f in folders} == set(first.run_ids.values())
    assert describe(plan(exp, other, EXP)[0]) == "reuse 2 / run 0"
    assert back.histories == first.histories and back.pooled.mar == first.pooled.mar
    assert back.wall_min == first.wall_min and back.decision_ms == first.decision_ms
    assert back.cpu_min == first.cpu_min and all(m > 0 for m in back.cpu_min)
    assert run_archive.restore(other, runs) == 0  # once
    client = MlflowClient(tracking_uri=other)
    rid = back.run_ids[0]
    tags = client.get_run(rid).data.tags
    assert tags["gne.archived_run_id"] == first.run_ids[0] and tags["gne.restored_from"].endswith(
        tags["gne.config_hash"])
    assert [f.path for f in client.list_artifacts(rid, "traces")] == [
        "traces/episode_001.npz", "traces/episode_003.npz"]
    # a record it cannot read is named and skipped, not fatal
    (folders[0] / "run.json").write_text("{not json")
    assert len(run_archive.archived(runs)) == 1 and "skipping" in capsys.readouterr().err


def test_run_names_and_overrides_as_the_ui_shows_them():
    """gne.label: the name as the tables print it plus what tells its config apart;
    gne.overrides: every override off the system's defaults; paths made relative."""
    from gne.store.display import command_overrides, config_overrides, display_tags, portable, system_experiment

    cmd = ("python -m gne.run env=acrobot guide=dqn_weak explorer=epsgreedy threads=1 "
           "tracking.uri=sqlite:///x.db explorer=random seed=3")
    assert command_overrides(cmd)[0] == "env=acrobot" and command_overrides("python -m pytest") is None
    # the system, seed, tracking, threads and a group at its default option are not the config
    assert config_overrides(command_overrides(cmd), "acrobot") == ["guide=dqn_weak", "explorer=epsgreedy"]
    assert config_overrides(["guide=acrobot", "guide=cartpole", "+hydra.x=1"], "acrobot") == ["guide=cartpole"]
    multi = display_tags("DQN(n=100,L=10)-EpsGreedyExplore", {"runner.kind": "iterated"},
                         ["env=acrobot", "guide=dqn_weak", "explorer=epsgreedy", "seed=3"], "acrobot", 3)
    assert multi == {"gne.label": "DQN(n=100,L=10)-EpsGreedyExplore(ε per rollout) [guide=dqn_weak]",
                     "gne.overrides": "guide=dqn_weak explorer=epsgreedy",
                     "mlflow.runName": "DQN(n=100,L=10)-EpsGreedyExplore(ε per rollout) [guide=dqn_weak]-seed3"}
    mf = display_tags("DQN", {"runner.kind": "model_free"}, ["runner=model_free", "budget.N=249"], "acrobot", 0)
    assert mf["gne.label"] == "model-free DQN [budget.N=249]"
    rs = display_tags("RSActor(n=100,L=10)", {}, ["env=acrobot", "seed=0"], "acrobot", 0)
    assert rs["gne.overrides"] == "(defaults)" and rs["gne.label"] == "RSActor(n=100,L=10)"
    assert "gne.overrides" not in display_tags("MBPO(DQN)", {}, None, "acrobot", 0)  # not run by Hydra
    root = project_root()
    assert portable(f"sqlite:///{root}/mlflow.db") == "sqlite:///mlflow.db"
    assert portable(f"a={root}/experiments/runs b=/elsewhere/x") == "a=experiments/runs b=/elsewhere/x"
    assert portable(str(root)) == "." and system_experiment("gne/acrobot", "acrobot") == "gne/acrobot"


def test_an_archived_run_of_one_experiment_restores_into_its_systems(new_store, tmp_path, make_cfg):
    """A committed record made before the per-system layout (experiment gne, absolute paths,
    no gne.label) restores into gne/acrobot, translated, and Table 1 reuses it there."""
    import shutil

    from gne.store import archive as run_archive

    folder = project_root() / "experiments" / "runs" / "e7b52d0e26d41f37"  # Table 1's model-free DQN
    rec = json.loads((folder / "run.json").read_text())
    assert rec["experiment"] == "gne"
    runs = tmp_path / "runs"
    shutil.copytree(folder, runs / folder.name)
    # the copy as it was archived, before `python -m gne.store.archive portable`: no gne.label
    # nor gne.overrides, the paths absolute
    root = project_root()
    aged = {**rec, "tags": {k: v for k, v in rec["tags"].items() if k not in ("gne.label", "gne.overrides")}}
    absolute = [("sqlite:///mlflow.db", f"sqlite:///{root}/mlflow.db"), ("archive: ", f"archive: {root}/"),
                ("tracking.archive=", f"tracking.archive={root}/"),
                ('"tracking.archive": "', f'"tracking.archive": "{root}/'),
                ('"gne.sweep": "', f'"gne.sweep": "{root}/')]
    for name, text in (("run.json", json.dumps(aged)), ("config.yaml", (folder / "config.yaml").read_text())):
        for relative, path in absolute:
            text = text.replace(relative, path)
        (runs / folder.name / name).write_text(text)
    assert str(root) in (runs / folder.name / "run.json").read_text()
    uri = new_store()
    assert run_archive.restore(uri, runs) == 1 and run_archive.restore(uri, runs) == 0
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("gne/acrobot")
    assert client.get_experiment_by_name("gne") is None and "Group by" in exp.tags["mlflow.note.content"]
    (run,) = client.search_runs([exp.experiment_id])
    tags, params = run.data.tags, run.data.params
    assert tags["gne.label"] == "model-free DQN [guide=dqn_paper budget.N=249]"
    assert tags["gne.overrides"] == "runner=model_free guide=dqn_paper budget.N=249"
    assert tags["mlflow.runName"] == "model-free DQN [guide=dqn_paper budget.N=249]-seed0"
    assert params["tracking.uri"] == "sqlite:///mlflow.db" and params["tracking.archive"] == "experiments/runs"
    assert tags["gne.sweep"].startswith("multirun/")
    assert "tracking.uri=sqlite:///mlflow.db" in tags["mlflow.source.name"]
    kept = {k: v for k, v in {**tags, **params}.items() if k != "gne.restored_from"}  # here: tmp_path
    assert not [v for v in kept.values() if v.startswith("/") or ":////" in v]
    assert tags["gne.config_hash"] == rec["tags"]["gne.config_hash"]  # what reuse matches, as it was
    yaml_text = Path(client.download_artifacts(run.info.run_id, "config.yaml", str(tmp_path))).read_text()
    assert "uri: sqlite:///mlflow.db" in yaml_text and "archive: experiments/runs" in yaml_text
    # what make ui prints: the experiment's runs table in the model-training view, sorted by MAR
    from gne.report.ui import experiment_urls

    assert experiment_urls(uri, "http://127.0.0.1:5000") == [
        ("gne/acrobot", f"http://127.0.0.1:5000/#/experiments/{exp.experiment_id}/runs"
                        "?workflowType=machine_learning&orderByKey=metrics.%60mar%60&orderByAsc=false")]
    t1 = load_experiment("table1")
    (rp,) = plan(t1, uri, "gne", seeds=[0], rows=[r for r in t1.rows if r.label == "model-free DQN"],
                 check_actor=False)
    assert describe(rp) == "reuse 1 / run 0" and rp.seeds[0].experiment == "gne/acrobot"
    assert collect(rp, uri, "gne", planned=1).pooled.mar == pytest.approx(rec["metrics"]["mar"]["value"])
    # gne.run by itself (experiment gne) reuses it too, where it now is
    from gne.run import run

    mar = run(make_cfg("runner=model_free", "guide=dqn_paper", "budget.N=249", f"tracking.uri={uri}", "seed=0"))
    assert mar == pytest.approx(rec["metrics"]["mar"]["value"][0])
    assert len(client.search_runs([exp.experiment_id])) == 1


def test_curves_drawn_over_their_first_episodes(tmp_path, monkeypatch):
    from gne.report import plots
    drawn = {}
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.setdefault("fig", fig) and path)
    rows = [TableRow("acrobot", "A", pool([MR0, MR1], [0, 1], 1.8, 200), rbar=1.8,
                     histories={0: MR0, 1: MR1})]
    figure(Experiment("e", "t", rows=[], kind="curves", options={"episodes": 3}), rows,
           tmp_path / "c", "unused", "t")
    (line,) = drawn["fig"].axes[0].get_lines()
    assert list(line.get_xdata()) == [0, 1, 2, 3] and len(MR0) > 4


def test_curves_over_each_envs_first_episodes_y_shared_within_an_env(tmp_path, monkeypatch):
    from gne.report import plots
    drawn = {}
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.setdefault("fig", fig) and path)
    rows = [TableRow(env, label, pool([MR0, MR1], [0, 1], 1.8, 200), rbar=1.8,
                     histories={0: MR0, 1: [x * scale for x in MR1]})
            for env, label, scale in (("acrobot", "RS, a", 1), ("acrobot", "DQN, b", 1), ("cartpole", "SAC, c", 100))]
    figure(Experiment("e", "t", rows=[], kind="curves",
                      options={"episodes": {"acrobot": 3}, "panels": ["RS", "DQN", "SAC"]}), rows,
           tmp_path / "c", "unused", "t")
    rs, dqn, sac = drawn["fig"].axes
    assert [len(ax.get_lines()[0].get_xdata()) for ax in (rs, dqn, sac)] == [4, 4, len(MR0)]
    assert rs.get_shared_y_axes().joined(rs, dqn) and not rs.get_shared_y_axes().joined(rs, sac)
    assert rs.get_ylim() == dqn.get_ylim() != sac.get_ylim()


def test_curves_in_one_panel_per_label_prefix(tmp_path, monkeypatch):
    from gne.report import plots
    drawn = {}
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.setdefault("fig", fig) and path)
    rows = [TableRow("acrobot", label, pool([MR0, MR1], [0, 1], 1.8, 200), rbar=1.8, histories={0: MR0, 1: MR1})
            for label in ("RSActor, a", "DQN-G&E, b", "RSActor, c", "other")]
    figure(Experiment("e", "t", rows=[], kind="curves", options={"panels": ["RSActor", "DQN"]}), rows,
           tmp_path / "c", "unused", "t")
    axes = drawn["fig"].axes
    assert [ax.get_title() for ax in axes] == ["acrobot: RSActor", "acrobot: DQN", "acrobot"]
    assert [len(ax.get_lines()) for ax in axes] == [2, 1, 1]
