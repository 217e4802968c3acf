"""The library stands alone: gne/report finds the artifact specs it is given (a folder of
spec files, ``$GNE_SPECS`` or the project's experiments/, or registered), never by
importing the repository's ``experiments`` package by name."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from gne.report import spec

GNE = Path(spec.__file__).resolve().parents[1]


def test_no_module_of_the_library_imports_experiments():
    imports = re.compile(r"^\s*(from|import)\s+experiments\b|import_module\([\"']experiments", re.M)
    found = [str(p.relative_to(GNE)) for p in GNE.rglob("*.py") if imports.search(p.read_text())]
    assert found == []


def test_a_spec_folder_is_passed_and_an_artifact_registered(tmp_path, monkeypatch):
    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "mine.py").write_text(
        "from gne.report.spec import Experiment, Row\n"
        "EXPERIMENT = Experiment(name='mine', title='t', rows=(Row('RS', ['explorer=random']),))\n")
    (folder / "helper.py").write_text("X = 1\n")  # no EXPERIMENT: not an artifact
    monkeypatch.setenv(spec.SPECS_ENV, str(folder))
    assert spec.available() == ["mine"]
    assert spec.load_experiment("mine").rows[0].label == "RS"
    with pytest.raises(SystemExit, match="no experiment 'table1' \\(have: mine\\)"):
        spec.load_experiment("table1")
    monkeypatch.setattr(spec, "REGISTERED", {})
    made = spec.register_experiment(spec.Experiment(name="other", title="o", rows=()))
    assert spec.load_experiment("other") is made and spec.available() == ["mine", "other"]


def test_the_projects_specs_are_found_by_default(monkeypatch):
    monkeypatch.delenv(spec.SPECS_ENV, raising=False)
    assert {"table1", "table6"} <= set(spec.available())
    assert spec.load_experiment("table6").name == "table6"
