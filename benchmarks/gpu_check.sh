#!/usr/bin/env bash
# GPU check (issue 13 item 5): one short prepared script for a lent NVIDIA GPU machine.
#
#   bash benchmarks/gpu_check.sh            # from the repository root (or anywhere: it cd's there)
#
# 1. Finds a Python that can import numpy, taichi, scipy and pytest: .venv/bin/python first (a venv
#    carried along with the working tree), then wheels in $WHEELS (default benchmarks/wheels/,
#    installed with --no-index into a temporary venv), then python3 (with the carried venv's
#    site-packages when its interpreter path does not exist here but the Python version matches).
#    No network: nothing is downloaded; a missing module is reported by name (exit 2).
# 2. Checks for CUDA (nvidia-smi and Taichi's CUDA backend). Without it: "no CUDA device", exit 0.
# 3. Runs the engine tests on CUDA in mode "particles" with their CPU tolerances
#    (tests/test_substrate.py T1-T5, tests/test_contact.py T6-T11, tests/test_engine.py T12 and the
#    contacts-vs-brute-force checks; TAICHI_SEG_TEST_ARCH=cuda, TAICHI_SEG_TEST_MODE=particles, see
#    tests/conftest.py) plus tests/test_gpu.py (CUDA against the CPU on one dense pack).
# 4. Measures simulated seconds per wall second on CUDA for C1 R = 1/4/16/64 and C2 256 x 100,
#    reference and fast profiles (benchmarks/step_throughput.py), and C1 R = 1 on this machine's CPU.
#
# Writes into $OUT (or benchmarks/results/gpu_check-<UTC time>/ when OUT is unset):
#   gpu_check.json (summary), engine_tests_cuda.txt/.xml, step_throughput_cuda.json,
#   step_throughput_cpu.json, nvidia-smi.txt, *.log. Bounded to ~8 min by per-step timeouts.
# Exit codes: 0 all ran and passed, or no CUDA device (status "no_cuda"); 1 engine tests failed
# on CUDA or the throughput run failed; 2 no usable Python (modules missing, named in the output).
set -u
cd "$(dirname "$0")/.." || exit 2
ROOT=$(pwd)
STAMP=$(date -u +%Y%m%dT%H%M%SZ)
OUT=${OUT:-$ROOT/benchmarks/results/gpu_check-$STAMP}
mkdir -p "$OUT"
T0=$(date +%s)
say() { echo "gpu_check: $*" | tee -a "$OUT/gpu_check.log" >&2; }
summary() {  # status, exit code, extra JSON fields
  local status=$1 code=$2 extra=${3:-}
  printf '{"status": "%s", "exit_code": %s, "when": "%s", "wall_seconds": %s, "python": "%s", "out": "%s"%s}\n' \
    "$status" "$code" "$STAMP" "$(( $(date +%s) - T0 ))" "${PY:-none}" "$OUT" "$extra" > "$OUT/gpu_check.json"
  say "status $status (exit $code); summary in $OUT/gpu_check.json"
  exit "$code"
}

# ---- 1. a Python with the modules -----------------------------------------------------------------
NEED='import numpy, taichi, pytest, scipy'   # what the engine tests and the benchmark import
PY=""
EXTRA_PATH=""
WHEELS=${WHEELS:-$ROOT/benchmarks/wheels}
if [ -x .venv/bin/python ] && .venv/bin/python -c "$NEED" >/dev/null 2>&1; then
  PY=.venv/bin/python
elif command -v python3 >/dev/null 2>&1 && ls "$WHEELS"/*.whl >/dev/null 2>&1; then
  # wheels carried along (no index, no network): a venv on top of the system's packages
  say "installing from $WHEELS (no index): $(ls "$WHEELS" | tr '\n' ' ')"
  VENV=${TMPDIR:-/tmp}/taichi-seg-gpu-check-venv
  python3 -m venv --system-site-packages "$VENV" >>"$OUT/gpu_check.log" 2>&1 \
    && "$VENV/bin/pip" install -q --no-index --find-links "$WHEELS" numpy taichi pytest scipy >>"$OUT/gpu_check.log" 2>&1
  if "$VENV/bin/python" -c "$NEED" >/dev/null 2>&1; then PY=$VENV/bin/python; else say "install from $WHEELS failed (see gpu_check.log)"; fi
fi
if [ -z "$PY" ]; then
  if [ -e .venv ]; then say ".venv/bin/python is not usable here (its interpreter: $(readlink -f .venv/bin/python 2>/dev/null || echo '?'))"; fi
  if command -v python3 >/dev/null 2>&1; then
    VER=$(python3 -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')
    SITE=$(ls -d .venv/lib/"$VER"/site-packages 2>/dev/null || true)
    if [ -n "$SITE" ] && PYTHONPATH="$ROOT:$ROOT/$SITE" python3 -c "$NEED" >/dev/null 2>&1; then
      PY=python3; EXTRA_PATH="$ROOT/$SITE"; say "using python3 ($VER) with the carried venv's $SITE"
    elif python3 -c "$NEED" >/dev/null 2>&1; then
      PY=python3
    else
      MISSING=$(python3 - <<'PYEOF' 2>/dev/null
import importlib.util
print(" ".join(m for m in ("numpy", "taichi", "pytest", "scipy") if importlib.util.find_spec(m) is None))
PYEOF
)
      say "no usable Python: python3 ($(python3 --version 2>&1)) lacks: ${MISSING:-?}; .venv not usable either."
      say "carry a .venv (built for the same Python version) with the working tree, put wheels in $WHEELS, or preinstall them"
      summary missing_modules 2 ", \"missing\": \"${MISSING:-unknown}\""
    fi
  else
    say "no python3 on PATH and no usable .venv"
    summary missing_python 2
  fi
fi
export PYTHONPATH="$ROOT${EXTRA_PATH:+:$EXTRA_PATH}${PYTHONPATH:+:$PYTHONPATH}"
say "python: $PY ($($PY --version 2>&1)), taichi $($PY -c 'import taichi; print(taichi.__version__)' 2>/dev/null | tail -1)"

# ---- 2. CUDA --------------------------------------------------------------------------------------
if command -v nvidia-smi >/dev/null 2>&1; then
  nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1 || true
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null | tee -a "$OUT/gpu_check.log" >&2
fi
CUDA=$($PY -c 'from taichi_seg import runtime; print(runtime.cuda_available())' 2>>"$OUT/gpu_check.log" | tail -1)
if [ "$CUDA" != "True" ]; then
  say "no CUDA device (nvidia-smi: $(command -v nvidia-smi >/dev/null && echo present || echo absent); Taichi CUDA: ${CUDA:-error}); nothing to check"
  summary no_cuda 0
fi
GPU=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)

# ---- 3. engine tests on CUDA, mode particles ------------------------------------------------------
say "engine tests on CUDA (mode particles), at most 270 s"
TAICHI_SEG_TEST_ARCH=cuda TAICHI_SEG_TEST_MODE=particles timeout 270 \
  $PY -m pytest tests/test_substrate.py tests/test_contact.py tests/test_engine.py tests/test_gpu.py \
  -p no:xdist -o addopts= -m "not slow" -q -rfEs -p no:cacheprovider --junitxml="$OUT/engine_tests_cuda.xml" > "$OUT/engine_tests_cuda.txt" 2>&1
TESTS_RC=$?
tail -n 25 "$OUT/engine_tests_cuda.txt" >&2
COUNTS=$($PY - "$OUT/engine_tests_cuda.xml" <<'PYEOF' 2>/dev/null
import sys, xml.etree.ElementTree as ET
try:
    s = ET.parse(sys.argv[1]).getroot()
    s = s if s.tag == "testsuite" else s.find("testsuite")
    t, f, e, k = (int(s.get(a, 0)) for a in ("tests", "failures", "errors", "skipped"))
    print(f'"tests": {t}, "failures": {f}, "errors": {e}, "skipped": {k}')
except Exception as exc:
    print(f'"tests": null, "junit_error": "{type(exc).__name__}"')
PYEOF
)
say "engine tests rc $TESTS_RC (${COUNTS:-no junit}; 124 = timed out)"

# ---- 4. throughput ------------------------------------------------------------------------------
say "throughput on CUDA: C1 R=1/4/16/64, C2 256x100, reference and fast, at most 170 s"
timeout 170 $PY benchmarks/step_throughput.py --arch cuda --systems c1:1 c1:4 c1:16 c1:64 c2:256 \
  --rounds 3 --periods 0.1 --no-lammps --out "$OUT/step_throughput_cuda.json" > "$OUT/step_throughput_cuda.log" 2>&1
BENCH_RC=$?
grep -v "^\[Taichi\]" "$OUT/step_throughput_cuda.log" | tail -n 12 >&2
say "throughput on this machine's CPU for comparison: C1 R=1, at most 60 s"
timeout 60 $PY benchmarks/step_throughput.py --arch cpu --systems c1:1 --rounds 2 --periods 0.05 --no-lammps \
  --out "$OUT/step_throughput_cpu.json" > "$OUT/step_throughput_cpu.log" 2>&1
CPU_RC=$?
say "throughput rc: cuda $BENCH_RC, cpu $CPU_RC (124 = timed out)"

EXTRA=", \"gpu\": \"$GPU\", \"engine_tests_rc\": $TESTS_RC, ${COUNTS:-\"tests\": null}, \"throughput_cuda_rc\": $BENCH_RC, \"throughput_cpu_rc\": $CPU_RC"
if [ "$TESTS_RC" -eq 0 ] && [ "$BENCH_RC" -eq 0 ]; then
  summary passed 0 "$EXTRA"
else
  summary failed 1 "$EXTRA"
fi
