"""The kernels' SIMD level is pinned before numpy, OpenCV and torch load (trip_exp/kernels.py):
AVX2 by default, the CPU's widest with TRIP_EXP_KERNELS=native, one line for an unknown
level, and nothing pinned once a library is loaded (the record then says so)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from helpers import unpinned_environment

from trip_exp import kernels

PROBE = """
import json, os, sys
{before}
import trip_exp, torch
from trip_exp.tracking.environment import kernel_level, mkl_path
print(json.dumps({{"aten": torch.backends.cpu.get_cpu_capability(), "level": kernel_level(),
                  "mkl": mkl_path(), "onednn": os.environ.get("ONEDNN_MAX_CPU_ISA")}}))
"""


def probe(level: str | None, before: str = "", **extra) -> dict:
    env = unpinned_environment(**extra, **({kernels.VARIABLE: level} if level else {}))
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(before=before)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_default_pins_avx2_and_records_it():
    got = probe(None)
    if kernels.runnable("avx2"):
        assert got == {"aten": "AVX2", "level": "avx2", "mkl": "COMPATIBLE", "onednn": "AVX2"}
    else:  # another architecture: nothing pinned, the record names what it ran at
        assert got["mkl"] == "auto" and got["onednn"] is None


def test_native_leaves_every_library_at_the_cpus_widest():
    got = probe("native")
    assert got["mkl"] == "auto" and got["onednn"] is None
    assert got["level"] == got["aten"].lower() or got["aten"] == "DEFAULT"


def test_a_variable_the_user_set_wins():
    got = probe(None, MKL_CBWR="AUTO")
    assert got["mkl"] == "AUTO"


def test_mkl_runs_the_pinned_branch_on_this_cpu():
    """MKL may run another branch than the one asked for: `MKL_CBWR=AVX2` falls back to AUTO
    on AMD CPUs, whose sums are not an Intel CPU's. Its own log says which it ran."""
    if not kernels.runnable("avx2"):
        return  # nothing pinned here (test_the_default_pins_avx2_and_records_it)
    code = "from trip_exp.tools.cpu_check import mkl_branch; print(mkl_branch())"
    out = subprocess.run(
        [sys.executable, "-c", code], env=unpinned_environment(), capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    ran = out.stdout.split()[-1]
    assert ran == "COMPATIBLE", ran


def test_nothing_is_pinned_once_a_library_is_loaded():
    got = probe(None, before="import numpy")
    assert got["mkl"] == "auto" and got["onednn"] is None
    assert got["level"] == got["aten"].lower()  # the record is what the process runs at


def test_an_unknown_level_is_one_line_naming_the_variable():
    env = os.environ | {kernels.VARIABLE: "sse9"}
    out = subprocess.run(
        [sys.executable, "-c", "import trip_exp"], env=env, capture_output=True, text=True
    )
    assert out.returncode == 1
    assert out.stderr.strip() == "error: TRIP_EXP_KERNELS='sse9': expected one of avx2, native"


def test_avx2_needs_an_x86_cpu_that_has_it():
    assert kernels.runnable("native", set())
    assert kernels.runnable("avx2", {"avx2"}) == (os.uname().machine in ("x86_64", "amd64"))
    assert not kernels.runnable("avx2", {"sse4_2"})
