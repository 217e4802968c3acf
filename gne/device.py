"""Where the tensors live: ``device=cpu`` (the default), ``cuda`` / ``cuda:N``, or ``auto``
(CUDA when present, else the CPU). The model, the planner's rollouts, the explorers and the
guide's networks all follow it; the real system and the traces stay on the CPU."""
from __future__ import annotations

import torch

from gne.errors import ConfigError


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as err:
        raise ConfigError(f"device={name!r} is not a torch device (cpu, cuda, cuda:N, auto)") from err
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={name} but CUDA is not available here (use device=cpu or device=auto)")
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"device={name!r}: only cpu and cuda are supported")
    return dev
