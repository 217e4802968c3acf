"""A tiny Hydra app wired like ``gne.run`` (the gne callback, ``gne.cli.cli``), for
tests of sweeps that survive failures and of one-line config errors, independent of the
project's own config. A job fails when its seed is in ``FAIL_SEEDS`` (comma-separated)."""
import os
import sys
from pathlib import Path

import hydra

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the checkout's gne

from gne.cli import cli  # noqa: E402
from gne.config import ConfigError  # noqa: E402


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg) -> float:
    if cfg.n < 1:
        raise ConfigError(f"n must be >= 1, got {cfg.n}")
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    (Path(cfg.out) / f"seed{cfg.seed}").write_text(cfg.mode.name)
    if str(cfg.seed) in os.environ.get("FAIL_SEEDS", "").split(","):
        raise RuntimeError(f"injected failure for seed {cfg.seed}")
    return float(cfg.seed)


if __name__ == "__main__":
    cli(main)()
