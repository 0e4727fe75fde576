"""The SIMD level the numerical libraries' kernels run at, pinned before any of them loads.

A net's bits depend on which kernels its sums ran in (a wider vector adds in another order,
and MKL picks its own code path per CPU vendor), so results made on an AVX-512 CPU are not an
AVX2 CPU's, nor an Intel CPU's an AMD one's unless MKL runs a branch both vendors run.
`trip_exp/__init__.py` calls `pin()` before numpy, OpenCV or torch is imported, so every
entry point (`python -m trip_exp`, `.pretraining`, `.data`) and the processes its launcher
spawns run at the level `TRIP_EXP_KERNELS` names: `avx2` (the default, and what the
committed results were made at: any x86-64 CPU with AVX2, Intel or AMD, gives the same bits;
`scripts/other_cpus.sh` checks it on emulated CPUs of both vendors) or `native` (each
library at the CPU's widest; faster on AVX-512, other bits). A variable the user set wins
over the pin's. Pinning is all or nothing: when a library is already loaded (trip_exp
imported after numpy in a notebook) nothing is pinned, and
`tracking.environment.kernel_level` records the level the process really runs at.
"""

from __future__ import annotations

import os
import platform
import sys

VARIABLE = "TRIP_EXP_KERNELS"
DEFAULT = "avx2"
PINS = {
    "avx2": {
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
        "OPENCV_CPU_DISABLE": "AVX512F,AVX512-SKX,AVX512-CLX,AVX512-COMMON,AVX512-ICL",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "ATEN_CPU_CAPABILITY": "avx2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        # MKL's only branch that Intel and AMD CPUs both run: its AVX2 branch is Intel's alone
        # (on AMD MKL falls back to AUTO, its own pick, and the sums differ from an Intel
        # CPU's: MKL_VERBOSE says "CNR:AUTO"; emulated, scripts/other_cpus.sh). SSE2 GEMMs,
        # the price of the same bits on both vendors (docs/reproducibility.md).
        "MKL_CBWR": "COMPATIBLE",
        "OPENBLAS_CORETYPE": "Haswell",
    },
    "native": {},
}
LIBRARIES = ("numpy", "cv2", "torch", "scipy")


def requested() -> str:
    """The level asked for: `TRIP_EXP_KERNELS`, else the default."""
    return os.environ.get(VARIABLE, "").strip().lower() or DEFAULT


def runnable(level: str, flags: set[str] | None = None) -> bool:
    """Whether this machine can run at `level`: AVX2 needs an x86-64 CPU that has it."""
    if level == "native":
        return True
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    return "avx2" in (flags if flags is not None else cpu_flags())


def cpu_flags() -> set[str]:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("flags"):
                return set(line.partition(":")[2].split())
    except OSError:
        pass
    return set()


def pin() -> str:
    """Set the pinned level's variables (those the user has not set) unless a library is
    loaded already or this machine cannot run the level; return the level asked for. An
    unknown level stops the program with one line naming the variable."""
    level = requested()
    if level not in PINS:
        sys.exit(f"error: {VARIABLE}={level!r}: expected one of {', '.join(PINS)}")
    if any(name in sys.modules for name in LIBRARIES) or not runnable(level):
        return level
    for name, value in PINS[level].items():
        os.environ.setdefault(name, value)
    return level
