import pytest

from gne.seeds import expand_seed_ranges, parse_seeds


@pytest.mark.parametrize("text, seeds", [
    ("3", [3]),
    ("0,1,2", [0, 1, 2]),
    ("0-4", [0, 1, 2, 3, 4]),
    ("range(5)", [0, 1, 2, 3, 4]),
    ("range(0,5)", [0, 1, 2, 3, 4]),
    ("range(2, 8, 3)", [2, 5]),
    ("0-2,7", [0, 1, 2, 7]),
    ("4,1,1,3-4", [1, 3, 4]),  # sorted, each once
    (" 5 ", [5]),
])
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["4-2", "range(3,3)", "", ",", "-1", "a", "1.5", "range(-1,2)"])
def test_parse_seeds_refuses(text):
    with pytest.raises(ValueError):
        parse_seeds(text)


def test_seed_range_expansion():
    assert expand_seed_ranges(["x", "seed=0-4", "env=acrobot"]) == ["x", "seed=range(0,5)", "env=acrobot"]
    assert expand_seed_ranges(["+seed=2-3", "++seed=1-1"]) == ["+seed=range(2,4)", "++seed=range(1,2)"]
    unchanged = ["seed=range(5)", "seed=0,1,2", "seed=3", "budget.n=1-2", "myseed=0-4"]
    assert expand_seed_ranges(unchanged) == unchanged
    with pytest.raises(SystemExit, match="empty"):
        expand_seed_ranges(["seed=4-1"])
    # what the rewrite produces is what parse_seeds reads back
    assert parse_seeds(expand_seed_ranges(["seed=0-4"])[0].split("=", 1)[1]) == [0, 1, 2, 3, 4]
