"""Another CPU gives this one's bits at the pinned level: the pipeline's pieces
(`trip_exp.tools.cpu_check`) under qemu-user emulating an Intel and an AMD AVX2 CPU, neither
this machine's (scripts/other_cpus.sh). Needs qemu-user (apt-get install qemu-user): without
it the test fails rather than skips, since nothing else here checks another vendor."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from helpers import unpinned_environment

from trip_exp.config import PROJECT_ROOT

pytestmark = pytest.mark.slow


def run(*models: str, **env: str) -> subprocess.CompletedProcess:
    assert shutil.which("qemu-x86_64"), "qemu-x86_64 not found: apt-get install qemu-user"
    return subprocess.run(
        ["bash", str(PROJECT_ROOT / "scripts" / "other_cpus.sh"), *models],
        env=unpinned_environment(**env),
        capture_output=True,
        text=True,
    )


def test_an_intel_and_an_amd_cpu_give_the_same_bits_at_the_pinned_level():
    out = run("Haswell", "EPYC-Rome")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "every piece the same bits" in out.stdout
    assert "Haswell COMPATIBLE" in out.stdout and "asked" not in out.stdout


def test_mkls_avx2_branch_would_not_give_them():
    """The pin before: MKL_CBWR=AVX2, which AMD CPUs do not run (MKL falls back to AUTO)."""
    out = run("Haswell", MKL_CBWR="AVX2")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "OTHER BITS" in out.stdout.split("gemm", 1)[1].splitlines()[0]
