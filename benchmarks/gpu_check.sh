#!/usr/bin/env bash
# The GPU check, one script of at most 10 minutes, to run the moment a CUDA machine is at hand:
#   1. the machine (nvidia-smi, torch, CUDA) and the packages the harness needs;
#   2. the training step on CUDA side by side: one net, K = 4 nets stacked in one vmapped step
#      (training/stacked.py), at the cpu profile (benchmarks/train.py, bf16 autocast on CUDA);
#   3. the smoke pipeline on CUDA: every approach of Table I and TripNet at profile=smoke,
#      one seed, into a fresh MLflow store;
#   4. the verdict path: the report of those runs (tables, claims, intervals, report.html).
# Its figures are another platform's (CUDA kernels, bf16): they are not the committed results'
# bits and are recorded as such (docs/performance.md). Everything lands in $OUT (default
# ./gpu_check): machine.txt, train.txt, smoke.log, report/, summary.txt.
#
#   bash benchmarks/gpu_check.sh                  # on a CUDA machine with the README's install
#   GPU_CHECK_WHEELS=wheels bash benchmarks/gpu_check.sh   # missing packages from carried wheels
#   GPU_CHECK_ALLOW_CPU=1 bash benchmarks/gpu_check.sh     # try the script itself on a CPU
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-$PWD/gpu_check}"
mkdir -p "$OUT"
PY="${PYTHON:-python}"
log() { echo "[gpu_check $(date +%H:%M:%S)] $*" | tee -a "$OUT/summary.txt"; }

# 1. The machine. A machine image with torch but not the harness's other packages can be given
# them as wheels (pip download --no-deps -r requirements.lock -d wheels, on a networked machine).
if [[ -n "${GPU_CHECK_WHEELS:-}" ]]; then
    "$PY" -m pip install -q --no-index --find-links "$GPU_CHECK_WHEELS" --no-deps \
        "$GPU_CHECK_WHEELS"/*.whl 2>&1 | tail -3 || true
    "$PY" -m pip install -q --no-deps --no-build-isolation -e . 2>&1 | tail -3
fi
if command -v nvidia-smi > /dev/null; then
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/machine.txt" 2>&1 || true
else
    echo "nvidia-smi: not found" > "$OUT/machine.txt"
fi
"$PY" - >> "$OUT/machine.txt" <<'EOF'
import importlib, platform, torch
print("python", platform.python_version(), "torch", torch.__version__,
      "cuda", torch.version.cuda, "available", torch.cuda.is_available())
if torch.cuda.is_available():
    print("device", torch.cuda.get_device_name(0))
missing = [m for m in ("hydra", "omegaconf", "mlflow", "cv2", "scipy", "matplotlib", "jinja2")
           if importlib.util.find_spec(m) is None]
print("missing packages:", ", ".join(missing) or "none")
EOF
cat "$OUT/machine.txt"
if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)"; then
    if [[ -z "${GPU_CHECK_ALLOW_CPU:-}" ]]; then
        log "no CUDA device: nothing measured (GPU_CHECK_ALLOW_CPU=1 runs the script on the CPU)"
        exit 2
    fi
    log "no CUDA device: running on the CPU to check the script, not the GPU"
fi
if grep -q "missing packages: [a-z]" "$OUT/machine.txt"; then
    log "packages missing (machine.txt): give them as wheels (GPU_CHECK_WHEELS)"
    exit 2
fi

# 2. The training step: one net against K stacked, the cpu profile's nets (about 2 minutes).
log "train step: plain, fast path, stacked (benchmarks/train.py)"
timeout 240 "$PY" benchmarks/train.py --repeats 2 2>&1 | tee "$OUT/train.txt" | tail -12

# 3. The smoke pipeline on CUDA: all of Table I and TripNet, one seed, a fresh store.
STORE="$OUT/mlflow.db"
rm -f "$STORE"
export MLFLOW_TRACKING_URI="sqlite:///$STORE"
log "smoke pipeline: 11 approaches and TripNet on CUDA (profile=smoke, seed 0)"
timeout 300 "$PY" -m trip_exp -m \
    +approach=none_rgb,none_hha,none_d,early_d,early_hha,mid_d,mid_hha,late_prop_d,late_prop_hha,late_overlay_d,late_overlay_hha,tripnet \
    profile=smoke tracking.uri="$MLFLOW_TRACKING_URI" tracking.experiment=gpu-check-smoke \
    > "$OUT/smoke.log" 2>&1 || { log "smoke pipeline FAILED (smoke.log)"; tail -20 "$OUT/smoke.log"; exit 1; }
tail -14 "$OUT/smoke.log"

# 4. The verdict path: intervals, claims and the page from those runs.
log "report: tables, claims, report.html"
timeout 120 "$PY" -m trip_exp.report --tracking-uri "$MLFLOW_TRACKING_URI" \
    --profile smoke --experiment gpu-check-smoke --out "$OUT/report" > "$OUT/report.log" 2>&1 \
    || { log "report FAILED (report.log)"; tail -20 "$OUT/report.log"; exit 1; }
ls "$OUT/report" | tr '\n' ' ' | tee -a "$OUT/summary.txt"; echo
log "done: $OUT (another platform's figures: not the committed results' bits)"
