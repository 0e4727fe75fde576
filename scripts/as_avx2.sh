#!/usr/bin/env bash
# Run a command as an AVX2-only x86-64 machine would: numpy, OpenCV, oneDNN, ATen, MKL and
# OpenBLAS restricted to their AVX2 kernels, on any AVX-512 CPU. The data bytes do not change
# (tests/test_twin_bytes.py); the trained nets do, and docs/reproducibility.md says how far the
# numbers and verdicts move. Usage, in a scratch clone:  scripts/as_avx2.sh dvc repro --force
set -euo pipefail
export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
export OPENCV_CPU_DISABLE="AVX512F,AVX512-SKX,AVX512-CLX,AVX512-COMMON,AVX512-ICL"
export ONEDNN_MAX_CPU_ISA=AVX2
export ATEN_CPU_CAPABILITY=avx2
export MKL_ENABLE_INSTRUCTIONS=AVX2
export OPENBLAS_CORETYPE=Haswell
exec "$@"
