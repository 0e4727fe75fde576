#!/usr/bin/env bash
# Does another CPU give this one's bits at the pinned kernel level? Runs
# `python -m trip_exp.tools.cpu_check` here and under qemu-user emulating each CPU model named
# (default: an Intel Haswell and an AMD EPYC Rome, both AVX2, neither this machine's), and
# prints which pieces agree (a net's line: its weights after 3 fine-tuning steps and its
# predictions). Needs qemu-user (Debian: apt-get install qemu-user); under emulation a run
# takes a few minutes. `qemu-x86_64 -cpu help` lists the models. Exit status 1 when any piece
# differs, 2 when a check cannot run (no qemu, an unknown model).
#
#   bash scripts/other_cpus.sh                    # Haswell EPYC-Rome
#   bash scripts/other_cpus.sh Skylake-Client EPYC-Milan
#   TRIP_EXP_KERNELS=native bash scripts/other_cpus.sh   # the CPUs' own kernels: expect differences
set -euo pipefail
cd "$(dirname "$0")/.."
models=("$@")
[ ${#models[@]} -gt 0 ] || models=(Haswell EPYC-Rome)
command -v qemu-x86_64 >/dev/null || { echo "error: qemu-x86_64 not found (apt-get install qemu-user)" >&2; exit 2; }
known=$(qemu-x86_64 -cpu help | awk '{print $2}' || true)  # it exits 1 after listing
for model in "${models[@]}"; do
  grep -qx -- "$model" <<<"$known" || { echo "error: qemu-x86_64 has no CPU model '$model' (qemu-x86_64 -cpu help lists them)" >&2; exit 2; }
done
python=$(python -c 'import sys; print(sys.executable)')
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export TRIP_EXP_NO_PROGRESS=1
cpuinfo() { grep -m1 "^$1" /proc/cpuinfo | cut -d: -f2 | xargs; }
echo "this machine: $(cpuinfo 'model name'), family $(cpuinfo 'cpu family') model $(cpuinfo 'model'), kernels ${TRIP_EXP_KERNELS:-avx2}"
"$python" -m trip_exp.tools.cpu_check >"$out/here.json"
for model in "${models[@]}"; do
  echo "emulating $model ..."
  qemu-x86_64 -cpu "$model" "$python" -m trip_exp.tools.cpu_check 2>"$out/$model.err" >"$out/$model.json" \
    || { grep -v "^qemu-x86_64: warning" "$out/$model.err" >&2; exit 2; }
done
"$python" - "$out" "${models[@]}" <<'PY'
import json, sys
from pathlib import Path
out, models = Path(sys.argv[1]), sys.argv[2:]
here = json.loads((out / "here.json").read_text())
others = {m: json.loads((out / f"{m}.json").read_text()) for m in models}
print(f"{'piece':<12}" + "".join(f"{m:>16}" for m in models))
same = True
for piece, digest in here["digests"].items():
    cells = ["same bits" if o["digests"][piece] == digest else "OTHER BITS" for o in others.values()]
    same &= all(c == "same bits" for c in cells)
    print(f"{piece:<12}" + "".join(f"{c:>16}" for c in cells))
ran = lambda r: r["mkl ran"] + ("" if r["mkl ran"] == r["mkl asked"] else f" (asked {r['mkl asked']})")
print(f"MKL's branch: here {ran(here)}; " + "; ".join(f"{m} {ran(o)}" for m, o in others.items()))
print("every piece the same bits" if same else "some pieces differ")
sys.exit(0 if same else 1)
PY
