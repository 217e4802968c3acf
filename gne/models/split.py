"""The fixed validation split (``model.valid_split=fixed``): a transition's side decided by
its content, so that one held out for validation stays held out in every later fit."""
from __future__ import annotations

import hashlib

import numpy as np


def fixed_validation(s: np.ndarray, a: np.ndarray, s2: np.ndarray, frac: float) -> np.ndarray:
    """Which transitions are validation ones: those whose (s, a, s') hashes below ``frac``.

    Args:
        s: [n, d_s] states.
        a: [n] or [n, d_a] actions.
        s2: [n, d_s] next states.
        frac: the validation fraction, in (0, 1).
    Returns:
        [n] bool: True for validation; at least one of each side when n >= 2.
    """
    n = len(s)
    rows = np.concatenate([np.asarray(x, dtype=np.float32).reshape(n, -1) for x in (s, a, s2)], axis=1)
    # blake2b of each row's bytes, as a uniform number in [0, 1): the same on every machine
    u = np.asarray([int.from_bytes(hashlib.blake2b(r.tobytes(), digest_size=8).digest(), "little")
                    for r in np.ascontiguousarray(rows)], dtype=np.float64) / 2.0**64
    valid = u < frac
    if n >= 2 and not valid.any():
        valid[int(np.argmin(u))] = True
    if n >= 2 and valid.all():
        valid[int(np.argmax(u))] = False
    return valid
