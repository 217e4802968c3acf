"""The artifacts' summary runs (gne.report.summary) and how bench/ui_check.py compares what
the UI shows with the committed tables: a real sqlite store, no browser (the browser run is
`make ui-check`, in CI)."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from gne.report import summary
from gne.store import store_client

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"


def _ui_check():
    spec = importlib.util.spec_from_file_location("ui_check", ROOT / "bench" / "ui_check.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _shown(table: dict) -> dict:
    """The runs table as the UI shows Table 1's summary runs when they are right."""
    cells = {}
    for label, (mar, mrcp) in table.items():
        value = mar.split(" ")[0]
        cells[summary.short_name(label)] = {"tags.`gne.mar`": mar, "tags.`gne.mrcp`": mrcp,
                                            "metrics.`mar`": value if value != "–" else "-", "cut": False}
    return cells


def test_compare_rows_fails_on_one_number_and_on_a_missing_row():
    check = _ui_check()
    table = check.md_rows((RESULTS / "table1.md").read_text(encoding="utf-8"))
    assert len(table) == 9 and table["DQN(n=100,L=10)-Guide&Explore"] == ("2.408 ± 0.136", "3920 ± 3327")
    shown = _shown(table)
    assert check.compare_rows(table, shown) == []
    broken = json.loads(json.dumps(shown))
    broken["DQN(n=100,L=10)-G&E"]["metrics.`mar`"] = "2.40950328"  # one number, third digit
    assert check.compare_rows(table, broken) == [
        "DQN(n=100,L=10)-G&E: metric mar '2.40950328' is not the table's 2.408"]
    del broken["MBPO(SAC)"]
    assert "row 'MBPO(SAC)' (run 'MBPO(SAC)') missing" in check.compare_rows(table, broken)
    broken["RSActor(n=100,L=10)"]["cut"] = True
    assert "RSActor(n=100,L=10): its name is cut in the runs table" in check.compare_rows(table, broken)


@pytest.mark.parametrize("stem", sorted(p.name.removesuffix(".rows.json") for p in RESULTS.glob("*.rows.json")))
def test_short_names_fit_and_tell_rows_apart(stem):
    rows = json.loads((RESULTS / f"{stem}.rows.json").read_text(encoding="utf-8"))["rows"]
    names = [summary.short_name(r["label"]) for r in rows]
    # what the chart view's run list shows of a name (about SHORT characters) tells rows apart
    assert len({n[:summary.SHORT] for n in names}) == len(names), names
    assert all(len(n) <= summary.SHORT + 3 for n in names), [n for n in names if len(n) > summary.SHORT]


def test_publish_one_run_per_row_kept_replaced_and_removed(tmp_path):
    """Summary runs of an artifact whose seed runs are not in the store: one run per row,
    the same run on a second publish, a changed row replaced, a dropped row deleted."""
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    record = {"artifact": "t", "experiment": "t", "rows": [
        {"label": "MBPO(DQN)", "env": "acrobot", "overrides": ["env=acrobot", "explorer=none"], "seeds": {"0": "a"}},
        {"label": "DQN(n=100,L=10)-EpsGreedyExplore(ε=0.0001)", "env": "acrobot",
         "overrides": ["env=acrobot"], "seeds": {"0": "b"}}]}
    exp_id = summary.publish(uri, "gne", record)
    client = store_client(uri)
    exp = client.get_experiment(exp_id)
    assert exp.name == "gne/t" and exp.tags["gne.kind"] == "artifact"
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"
    view = json.loads(exp.tags["mlflow.sharedViewState.gne"])
    assert view["runsHiddenMode"] == "SHOW_ALL" and view["chartsSearchFilter"] == "mean_reward"
    runs = {r.info.run_name: r for r in client.search_runs([exp_id])}
    assert set(runs) == {"MBPO(DQN)", "DQN-εGreedy ε=0.0001"}
    long = runs["DQN-εGreedy ε=0.0001"].data.tags
    assert long["gne.label"] == "DQN(n=100,L=10)-EpsGreedyExplore(ε=0.0001)" and long["gne.mar"] == "–"
    assert summary.publish(uri, "gne", record) == exp_id
    again = {r.info.run_name: r.info.run_id for r in client.search_runs([exp_id])}
    assert again == {k: r.info.run_id for k, r in runs.items()}  # unchanged: the same runs
    record["rows"][0]["seeds"]["1"] = "c"
    record["rows"].pop(1)
    summary.publish(uri, "gne", record)
    last = client.search_runs([exp_id])
    assert [r.info.run_name for r in last] == ["MBPO(DQN)"] and last[0].info.run_id != runs["MBPO(DQN)"].info.run_id


def test_labels_read_as_the_tables_name_the_rows():
    """No override equal to the default in a label (guide=sac is Cartpole's guide); Table 1's
    G&E reads as Table 1 prints it (value=bootstrap is what Guide&Explore means), a G&E on the
    default value says so; the config hash is not a display tag's business (label only)."""
    from gne.store.display import display_tags

    sac = display_tags("SAC(n=500,L=20)-Guide&Explore", {},
                       ["env=cartpole", "guide=sac", "explorer=heating", "value=bootstrap", "seed=3"], "cartpole", 3)
    assert sac["gne.label"] == "SAC(n=500,L=20)-Guide&Explore"
    assert sac["gne.overrides"] == "explorer=heating value=bootstrap"
    mbpo = display_tags("MBPO(SAC)", {}, ["env=cartpole", "guide=sac", "explorer=none"], "cartpole", 0)
    assert mbpo["gne.label"] == "MBPO(SAC)"
    assert display_tags("MBPO(SAC)", {}, ["guide=sac_sbx", "explorer=none"], "cartpole", 0)["gne.label"] == \
        "MBPO(SAC) [guide=sac_sbx]"
    dqn = display_tags("DQN(n=100,L=10)-Guide&Explore", {}, ["env=acrobot", "explorer=heating", "value=bootstrap"],
                       "acrobot", 0)
    assert dqn["gne.label"] == "DQN(n=100,L=10)-Guide&Explore"
    total = display_tags("DQN(n=100,L=10)-Guide&Explore", {}, ["explorer=heating"], "acrobot", 0)
    assert total["gne.label"] == "DQN(n=100,L=10)-Guide&Explore [value=total]"
    # a preset that composes value=bootstrap: the params say so, not the group's default
    preset = display_tags("DQN(n=100,L=10)-Guide&Explore", {"value.kind": "bootstrap"}, ["preset=agent"],
                          "acrobot", 0)
    assert preset["gne.label"] == "DQN(n=100,L=10)-Guide&Explore [preset=agent]"
