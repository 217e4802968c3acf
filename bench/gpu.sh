#!/usr/bin/env bash
# CPU and GPU side by side in one run (bench/bench_gpu.py), about 8 minutes on a CUDA machine:
#   RS(n=100000,L=20) decision time, a DQN(n=100,L=10)-Guide&Explore decision (eager and
#   compiled: planner.compile=true), the guide's
#   gradient steps per second, and one short RSActor(n=100000,L=20) seed (N=1, T=50).
#   bench/gpu.sh                 both columns (the CPU one alone, said so, without CUDA)
#   bench/gpu.sh --cpu-only      the CPU column with small counts: a check of the script
#   CPU_ONLY=1 bench/gpu.sh      the same
# Needs a CUDA build of torch for the GPU column: PY=/path/to/python bench/gpu.sh
# (default .venv/bin/python). Extra arguments go to bench/bench_gpu.py (--threads, --out).
# The Table 1 row marked "needs GPU": `make table1 GPU=1 SET=device=cuda`.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export MUJOCO_GL=${MUJOCO_GL:-disable}
args=("$@")
if [[ "${CPU_ONLY:-0}" == 1 && ! " ${args[*]-} " =~ " --cpu-only " ]]; then
  args+=(--cpu-only)
fi
if [[ " ${args[*]-} " =~ " --cpu-only " ]]; then
  exec nice -n 10 "$PY" bench/bench_gpu.py "${args[@]}"  # a check on a shared machine
fi
exec timeout 900 "$PY" bench/bench_gpu.py "${args[@]}"
