"""A Slurm sweep that cannot be submitted says so in one line (exit 1): sbatch refusing the
array, or no Slurm on this machine."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFUSAL = "sbatch: error: Batch job submission failed: Invalid partition name specified"


@pytest.mark.parametrize("slurm, line", [
    (True, f"error: hydra/launcher=slurm: sbatch failed, no job was submitted: {REFUSAL}"),
    (False, 'error: hydra/launcher=slurm: Could not detect "srun", are you indeed on a slurm cluster? '
            "(Slurm's commands are not on PATH)"),
])
def test_a_sweep_slurm_refuses_is_one_line(tmp_path, slurm, line):
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    path = os.environ["PATH"]
    if slurm:  # Slurm's commands, sbatch refusing every job
        (bin_ / "srun").write_text("#!/bin/sh\nexit 0\n")
        (bin_ / "sbatch").write_text(f"#!/bin/sh\necho '{REFUSAL}' >&2\nexit 1\n")
        for f in bin_.iterdir():
            f.chmod(0o755)
        path = f"{bin_}{os.pathsep}{path}"
    else:  # no srun anywhere on PATH but python's own folder
        path = str(Path(sys.executable).parent)
    env = {**os.environ, "PATH": path, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    r = subprocess.run([sys.executable, "-m", "gne.run", "-m", "hydra/launcher=slurm", "budget=smoke",
                        f"hydra.sweep.dir={tmp_path / 'sweep'}", f"tracking.uri=sqlite:///{tmp_path / 'm.db'}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and r.stderr == line + "\n", r.stderr[-2000:]
