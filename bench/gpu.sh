#!/usr/bin/env bash
# GPU figures for the README (issue #9), a few minutes of GPU time on a CUDA machine:
#   1. decision ms/step of RSActor(n=100000,L=20) and DQN(n=100,L=10)-Guide&Explore;
#   2. wall time of an RSActor(n=100000,L=20) seed at the paper's Acrobot budget, measured
#      over GPU_N episodes (default 3) and extrapolated to N=100 (the Table 1 row marked
#      "needs GPU"; run `make table1 GPU=1 SET=device=cuda` for the real row).
# Needs a CUDA build of torch: PY=/path/to/python bench/gpu.sh (default .venv/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export MUJOCO_GL=${MUJOCO_GL:-disable}
"$PY" -c 'import sys, torch
sys.exit(0 if torch.cuda.is_available() else
         "bench/gpu.sh: no CUDA device (torch %s, cuda %s): run it on a machine with an NVIDIA GPU and a CUDA torch" % (torch.__version__, torch.version.cuda))'
"$PY" -c 'import torch; print("device:", torch.cuda.get_device_name(0), "torch", torch.__version__)'
"$PY" bench/bench_planning.py --device cuda --decisions 50 --grid 100x10 100000x20 --no-loop
N=${GPU_N:-3}
store=$(mktemp -d)
start=$(date +%s.%N)
timeout 900 "$PY" -m gne.run device=cuda explorer=random budget.n=100000 budget.L=20 budget.N="$N" \
  progress=true tracking.uri="sqlite:///$store/gpu.db" 2>&1 | grep -E "episode|done" || true
end=$(date +%s.%N)
"$PY" -c "w=$end-$start; n=$N; print(f'RSActor(n=100000,L=20): {w:.0f} s for {n} episodes + the random one -> '
          f'about {w/(n+1)*101/60:.0f} min per seed at N=100 (model fits grow with the data: a lower bound)')"
rm -rf "$store"
