"""Seed ranges, written once for the whole package (placeholder until the report branch
lands its parser)."""
from __future__ import annotations

import re

_SEED_RANGE = re.compile(r"^(?P<key>[+~]{0,2}seed)=(?P<a>\d+)-(?P<b>\d+)$")


def expand_seed_ranges(argv: list[str]) -> list[str]:
    """Rewrite ``seed=A-B`` (inclusive) to Hydra's ``seed=range(A,B+1)``."""
    out = []
    for arg in argv:
        m = _SEED_RANGE.match(arg)
        if m:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise SystemExit(f"error: seed range {a}-{b} is empty (write low-high)")
            arg = f"{m['key']}=range({a},{b + 1})"
        out.append(arg)
    return out
