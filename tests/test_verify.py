"""gne.report.verify on a tiny synthetic archive: an artifact made again from its archived runs
matches its committed files; a changed committed file fails with its diff; an artifact with
runs missing from the archive fails as incomplete unless it is listed as known.

The real check, every committed artifact from the committed archive, is ``make verify``.
"""
import csv as csv_module
import io
import shutil

from gne.report.make import make
from gne.report.spec import Experiment, Row
from gne.report.verify import FROZEN, KNOWN_INCOMPLETE, Target, normalized, same_data, stems, targets, verify
from gne.store import project_root
from tests.helpers import REPO
from tests.test_archive import SMOKE, synthetic_record

ROW = Row("RSActor(n=16,L=4)", ("budget=smoke",))


def test_verify_catches_a_changed_committed_file(new_store, tmp_path, capsys):
    exp = Experiment("t", "synthetic", rows=[ROW], seeds=(0, 1))
    archive, results = tmp_path / "runs", tmp_path / "results"
    synthetic_record(archive, SMOKE, 0, [0.2, 0.9, 1.4, 1.6])
    second = synthetic_record(archive, SMOKE, 1, [0.1, 1.1, 1.9, 2.3])
    # "committed": what make writes from another store (its notes name that store)
    make(exp, new_store("made.db"), out=str(results / "t"), archive=archive)
    assert "reuse 2 / run 0" in capsys.readouterr().out

    def check(known=None):
        code = verify([Target("t", exp)], results, archive, uri=new_store(f"v{len(calls)}.db"),
                      known=known or {})
        calls.append(code)
        return code, capsys.readouterr().out

    calls: list[int] = []
    code, out = check()
    assert code == 0, out
    assert "t: identical: 2 run(s) reused; t.md, t.csv" in out
    assert "verify: ok: 1 artifact(s): 1 identical" in out

    csv = results / "t.csv"
    good = csv.read_text()
    mar = next(csv_module.DictReader(io.StringIO(good)))["mar"]  # the row's MAR as written
    assert float(mar) > 0
    bent = f"{float(mar) + 0.001!r}"  # as if the committed table had another number
    csv.write_text(good.replace(f",{mar},", f",{bent},", 1))
    code, out = check()
    assert code == 1
    assert "t: differs" in out and "--- committed/t.csv" in out and "+++ from-archive/t.csv" in out
    assert f'-acrobot,"RSActor(n=16,L=4)",,{bent},' in out and f'+acrobot,"RSActor(n=16,L=4)",,{mar},' in out
    assert out.strip().splitlines()[-1].startswith("verify: FAILED: 1 artifact(s): 1 differs")
    csv.write_text(good)

    # a table committed at fewer seeds than its experiment's (`make --seeds 0`) is made at those
    make(exp, new_store("one.db"), seeds=(0,), out=str(results / "t0"), archive=archive)
    capsys.readouterr()
    code = verify([Target("t0", exp)], results, archive, uri=new_store("verify-one.db"), known={})
    out = capsys.readouterr().out
    assert code == 0 and "t0: identical: 1 run(s) reused" in out, out

    shutil.rmtree(second)  # seed 1's run is no longer archived
    code, out = check()
    assert code == 1 and "t: incomplete: 1 run(s) missing from the archive (rows: RSActor(n=16,L=4))" in out
    assert "verify: FAILED: 1 artifact(s): 1 incomplete" in out
    code, out = check(known={"t": "seed 1 being remade"})
    assert code == 0 and "t: known incomplete: 1 run(s) missing" in out and "seed 1 being remade" in out


def test_only_the_store_name_is_ignored():
    made = "- seeds 0,1; a sqlite store v.db outside the project, experiment 'gne'\n| x | 1.0 |\n"
    committed = "- seeds 0,1; the project's store mlflow.db, experiment 'gne'\n| x | 1.0 |\n"
    assert normalized(made) == normalized(committed)
    assert normalized(made.replace("0,1;", "0;")) != normalized(committed)  # the seeds count
    assert normalized(made.replace("'gne'", "'other'")) != normalized(committed)
    assert normalized(made.replace("1.0", "1.1")) != normalized(committed)


def test_numbers_compare_but_for_their_last_bits():
    # a mean over seeds as numpy's AVX2 and AVX512 reductions round it
    committed = "last epoch,182,0.2062346481507546\nlast epoch,183,-1.8257136668661682\n"
    assert same_data(committed, committed.replace("0.2062346481507546", "0.20623464815075462"))
    assert not same_data(committed, committed.replace("0.2062346481507546", "0.2062346481607546"))
    assert not same_data(committed, committed.replace("183", "184"))  # the text between them counts
    assert not same_data(committed, committed + "last epoch,184,1.0\n")


@REPO
def test_every_committed_file_is_an_artifact_or_listed():
    """Each committed data file has an experiment that makes it, or is frozen with a reason;
    the lists name only committed artifacts."""
    results = project_root() / "experiments" / "results"
    names = stems(results)
    todo, unknown = targets(names, FROZEN)
    assert not unknown and todo
    assert {t.stem for t in todo if t.quick} <= {n for n in names if n.endswith(".quick")}
    assert set(KNOWN_INCOMPLETE) <= {t.stem for t in todo} and set(FROZEN) <= set(names)
