#!/usr/bin/env bash
# The GPU path, measured in one short run on a machine with a GPU (issue: speed and devices).
#
#   bash benchmarks/gpu_check.sh [OUT]     # OUT: where the figures go (default results/gpu)
#
# Needs a Python whose jax sees the GPU (pip install "jax[cuda12]") and this repository's
# dependencies (pip install -e .); PYTHON picks the interpreter (default: .venv/bin/python if it
# exists, else python3). Runs, each under its own time limit so that one slow step leaves the
# others their figures:
#   1. the physics throughput benchmark up to 1,048,576 lanes, float32 and float64;
#   2. a 1,000-seed 2b solve (results JSON, wall and compile time);
#   3. a 10,000-run sweep: 100 configurations x 100 seeds of 2b, budget 20,000 evaluations;
#   4. the compile-time benchmark at 1,024 and 1,048,576 lanes.
# Writes OUT/device.txt, OUT/throughput.json, OUT/solve_2b_1000.json, OUT/sweep/results.json,
# OUT/compile.json and OUT/log.txt (everything printed). Record the figures in the README with the
# card named in device.txt. It stops at once, with a message, where jax sees no GPU.
set -u
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$here/results/gpu}
mkdir -p "$out"
if [ -z "${PYTHON:-}" ]; then
  if [ -x "$here/.venv/bin/python" ]; then PYTHON=$here/.venv/bin/python; else PYTHON=python3; fi
fi
export PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1 COSYNE_JAX_CACHE=off
cd "$here" || exit 1
log=$out/log.txt
: >"$log"
say() { echo "$@" | tee -a "$log"; }

if ! "$PYTHON" - >"$out/device.txt" 2>>"$log" <<'EOF'
import sys
import jax
gpus = [d for d in jax.devices() if d.platform == "gpu"]
print(f"jax {jax.__version__}; devices: {jax.devices()}")
for d in gpus:
    print(f"card: {getattr(d, 'device_kind', d)}")
sys.exit(0 if gpus else 3)
EOF
then
  say "gpu_check: jax sees no GPU ($(tail -n 1 "$out/device.txt" 2>/dev/null)); nothing measured"
  exit 3
fi
say "$(cat "$out/device.txt")"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader >>"$out/device.txt" 2>/dev/null

status=0
step() {  # step LIMIT_S NAME COMMAND...
  local limit=$1 name=$2
  shift 2
  say "== $name (limit ${limit} s): $*"
  local t0=$SECONDS
  timeout "$limit" "$@" 2>&1 | tee -a "$log"
  local rc=${PIPESTATUS[0]}
  say "== $name: exit $rc after $((SECONDS - t0)) s"
  [ "$rc" -eq 0 ] || status=1
}

step 150 throughput "$PYTHON" benchmarks/physics_throughput.py \
  --batches 1024,16384,262144,1048576 --total-steps 100000000 --json "$out/throughput.json"
step 150 solve "$PYTHON" -m experiments.cli solve --task 2b --seeds 1000 \
  --json "$out/solve_2b_1000.json"
step 200 sweep "$PYTHON" -m experiments.cli sweep --task 2b --seeds 100 --max-evals 20000 \
  --grid mutation_rate=0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0 \
  cauchy_scale=0.5,1.0,1.5,2.0,2.5,3.0,4.0,5.0,7.0,10.0 \
  --out "$out/sweep"
step 90 compile "$PYTHON" benchmarks/compile_scaling.py --json "$out/compile.json"
say "gpu_check: done (status $status); figures in $out"
exit $status
