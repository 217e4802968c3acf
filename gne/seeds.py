"""Seed lists as users write them, one parser for the whole package.

``parse_seeds`` reads a seed list (``--seeds`` of ``gne.report.make``); ``expand_seed_ranges``
rewrites ``seed=A-B`` on a ``gne.run`` command line to the ``seed=range(A,B+1)`` that Hydra's
sweeper understands (Hydra itself reads ``seed=0,1,2`` and ``seed=range(5)``).
``global_rngs`` / ``set_global_rngs``: the state of the global RNGs (torch, numpy, python)
as one value, for checkpoints and for calls (SB3's ``load``) that reseed them.
``episode_seed`` / ``seed_everything``: the seed of each episode of a run, and the reseeding of
all three global RNGs with it (the loop's, a fit's, a served decision's).
"""
from __future__ import annotations

import random
import re

_RANGE_CALL = re.compile(r"^range\(\s*(\d+)\s*(?:,\s*(\d+)\s*)?(?:,\s*(\d+)\s*)?\)$")
_SEED_RANGE_ARG = re.compile(r"^(?P<key>[+~]{0,2}seed)=(?P<a>\d+)-(?P<b>\d+)$")


def _inclusive(a: int, b: int, text: str) -> range:
    if b < a:
        raise ValueError(f"seed range {text} is empty (write low-high)")
    return range(a, b + 1)


def parse_seeds(text: str) -> list[int]:
    """Sorted unique seeds of ``"3"``, ``"0,1,2"``, ``"0-4"`` (inclusive), ``"range(5)"``,
    ``"range(0,5)"`` (Hydra's, end excluded) or a comma-separated mix (``"0-2,7"``).

    Raises ValueError on an empty range, a negative or non-integer seed, or no seed at all.
    """
    text = text.strip()
    seeds: set[int] = set()
    m = _RANGE_CALL.match(text)
    if m:  # a whole range(...) call: its commas are its arguments, not a list
        args = [int(x) for x in m.groups() if x is not None]
        r = range(*args)
        if len(r) == 0:
            raise ValueError(f"seed range {text} is empty")
        seeds.update(r)
    else:
        for part in (p.strip() for p in text.split(",")):
            if not part:
                continue
            if "-" in part[1:]:  # "A-B"; a leading "-" is a negative seed, refused below
                a, b = part.split("-", 1)
                seeds.update(_inclusive(int(a), int(b), part))
            else:
                seeds.add(int(part))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"bad seed list {text!r} (e.g. 3, 0,1,2, 0-4 or range(5))")
    return sorted(seeds)


def expand_seed_ranges(argv: list[str]) -> list[str]:
    """Rewrite every ``seed=A-B`` (inclusive; also ``+seed=``/``++seed=``/``~seed=``) to
    Hydra's ``seed=range(A,B+1)``; other arguments pass through unchanged.

    An empty range (``seed=4-1``) exits with a message (SystemExit), before Hydra starts.
    """
    out = []
    for arg in argv:
        m = _SEED_RANGE_ARG.match(arg)
        if m:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise SystemExit(f"error: seed range {a}-{b} is empty (write low-high)")
            arg = f"{m['key']}=range({a},{b + 1})"
        out.append(arg)
    return out


def global_rngs() -> tuple:
    """The state of torch's, numpy's and python's global RNGs."""
    import numpy as np  # here: a command line's seeds are read without numpy and torch
    import torch

    return torch.get_rng_state(), np.random.get_state(), random.getstate()


def set_global_rngs(rngs: tuple) -> None:
    """Put back a :func:`global_rngs` state."""
    import numpy as np  # as in global_rngs
    import torch

    torch.set_rng_state(rngs[0])
    np.random.set_state(rngs[1])
    random.setstate(rngs[2])


def episode_seed(seed: int, tau: int) -> int:
    """A 32-bit seed for episode τ of run ``seed`` (independent streams per episode)."""
    import numpy as np  # as in global_rngs

    return int(np.random.SeedSequence([seed, tau]).generate_state(1)[0])


def seed_everything(seed: int) -> None:
    """Seed python's ``random``, numpy's and torch's global RNGs with ``seed``: what every
    episode starts with, so that a stochastic brick drawing from them is reproducible."""
    import numpy as np  # as in global_rngs
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
