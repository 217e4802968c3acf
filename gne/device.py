"""Where the tensors live: ``device=cpu`` (the default), ``cuda`` / ``cuda:N``, or ``auto``
(CUDA when present, else the CPU). The model, the planner's rollouts, the explorers and the
guide's networks all follow it; the real system and the traces stay on the CPU."""
from __future__ import annotations

import re
from typing import TYPE_CHECKING

from gne.errors import ConfigError

if TYPE_CHECKING:
    import torch

_CPU = re.compile(r"cpu(:\d+)?")


def check_device(name: str) -> None:
    """Refuse a device this machine cannot use, as :func:`resolve_device` would; torch is
    imported only to ask for CUDA or to read a name that is not plainly the CPU (validating
    a config on the CPU needs no torch).

    Args:
        name: ``device=`` of the config.
    Raises:
        ConfigError: naming the device.
    """
    if name != "auto" and not _CPU.fullmatch(name):
        resolve_device(name)


def resolve_device(name: str) -> torch.device:
    """The torch device of ``device=``.

    Args:
        name: ``cpu``, ``cuda``, ``cuda:N`` or ``auto``.
    Returns:
        the device.
    Raises:
        ConfigError: not a device, not supported, or CUDA asked for where there is none.
    """
    import torch  # here, not above: check_device must not load it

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
