"""The twin and its HHA are the same bytes whichever SIMD kernels the CPU gets.

numpy, OpenCV, OpenBLAS and glibc pick kernels by the instruction set at run time; some round
differently (numpy's AVX-512 arctan2 and power, OpenCV's float filters with and without FMA).
An AVX2 machine is simulated on this one by restricting that dispatch in a subprocess (and an
x86-64 baseline machine without AVX at all), so one machine can catch what only another would
show. Before the renderer's pixel path was made CPU-independent (trip_exp/data/twin/exact.py),
the AVX2 restriction changed 2 of 8 colour frames here, and the wall below got another HHA.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from trip_exp.config import PROJECT_ROOT

AVX2 = {  # what an AVX2-only x86-64 machine runs (numpy X86_V3, OpenBLAS Haswell kernels)
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENCV_CPU_DISABLE": "AVX512F,AVX512-SKX,AVX512-CLX,AVX512-COMMON,AVX512-ICL",
    "OPENBLAS_CORETYPE": "Haswell",
}
BASELINE = {  # an x86-64-v2 machine: no AVX, no FMA, in numpy, OpenCV, OpenBLAS and libm
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENCV_CPU_DISABLE": "AVX,AVX2,FMA3,AVX512F,AVX512-SKX,AVX512-CLX,AVX512-COMMON",
    "OPENBLAS_CORETYPE": "Nehalem",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
}

# Scenes where the HHA's gravity estimate is degenerate: a wall filling the view (no floor;
# the smallest eigenvalue is tied) and a tilted plane.
DEGENERATE = """
import hashlib, json
import numpy as np
from numpy._core._multiarray_umath import __cpu_features__ as features
from trip_exp.data import hha
K = hha.kinect2_matrix(60, 80)
yy, xx = np.mgrid[0:60, 0:80]
scenes = {"wall": np.full((60, 80), 1.5), "slanted wall": 1.5 + 0.01 * xx}
out = {name: hha.encode(d, K) for name, d in scenes.items()}
print(json.dumps({
    "digests": {n: hashlib.sha256(h.tobytes()).hexdigest() for n, h in out.items()},
    "wall_height_min": int(out["wall"][..., 1].min()),
    "x86_v4": bool(features["X86_V4"]), "x86_v3": bool(features["X86_V3"]),
}))
"""


def _environment(restrict: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in AVX2 and k not in BASELINE}
    # native unless restricted here: trip_exp's own pin (trip_exp/kernels.py) would hide the
    # widest kernels this test compares against
    return env | {"TRIP_EXP_NO_PROGRESS": "1", "TRIP_EXP_KERNELS": "native"} | restrict


def _render(out: Path, restrict: dict, jobs: int) -> dict:
    """Digest of every file of a small twin with its HHA, and of the degenerate scenes' HHA."""
    args = ["synth", "--seed", "3", "--height", "90", "--width", "160", "--frames", "2,2,2,2"]
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp.data", *args, "--out", str(out), "--jobs", str(jobs)],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        env=_environment(restrict),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    files = {
        str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(out.rglob("*"))
        if p.is_file()
    }
    probe = subprocess.run(
        [sys.executable, "-c", DEGENERATE],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        env=_environment(restrict),
    )
    assert probe.returncode == 0, probe.stderr[-2000:]
    return {"files": files, **json.loads(probe.stdout.splitlines()[-1])}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return _render(tmp_path_factory.mktemp("twin") / "native", {}, jobs=1)


@pytest.mark.parametrize(("name", "restrict"), [("avx2", AVX2), ("baseline", BASELINE)])
def test_restricted_simd_and_two_workers_give_the_same_bytes(reference, tmp_path, name, restrict):
    other = _render(tmp_path / name, restrict, jobs=2)
    assert not other["x86_v4"], "the restriction did not reach numpy"
    if name == "baseline":
        assert not other["x86_v3"]
    assert len(reference["files"]) > 40  # colour, depth, labels, HHA, HHA_2 of 8 frames
    differ = sorted(f for f in reference["files"] if reference["files"][f] != other["files"][f])
    assert other["files"].keys() == reference["files"].keys()
    assert not differ, f"{len(differ)} files differ with {name} dispatch: {differ[:5]}"
    assert other["digests"] == reference["digests"]


def test_a_wall_without_floor_keeps_gravity_vertical(reference):
    """A wall 1.5 m ahead fills the view: every normal points at the camera, so the normals
    say nothing about which way is up within the wall's plane (a tied eigenvalue). The estimate
    keeps its start, the camera's vertical, and the floor falls back to 130 cm below the camera:
    the lowest pixel, 75 cm below, is 55-56 cm up. A tipped gravity (what LAPACK's choice
    among tied eigenvectors gave on some CPUs) measured heights along the wall instead: 0."""
    assert reference["wall_height_min"] == 56


def _clone(tmp_path: Path) -> Path:
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(PROJECT_ROOT), str(clone)], check=True)
    return clone


def _dvc(clone: Path, *args: str, restrict: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dvc", *args],
        cwd=clone,
        capture_output=True,
        text=True,
        env=_environment(restrict or {}),
    )


@pytest.mark.slow
@pytest.mark.parametrize(("name", "restrict"), [("native", {}), ("avx2", AVX2)])
def test_a_fresh_clone_renders_the_committed_twin_and_hha(tmp_path, name, restrict):
    """The data and hha stages rerun from scratch in a fresh clone (on this CPU, and as an
    AVX2 machine would run them) give exactly the committed bytes and dvc.lock's hashes."""
    clone = _clone(tmp_path)
    for stage in ("data", "hha"):
        proc = _dvc(clone, "repro", "--force", "--single-item", stage, restrict=restrict)
        assert proc.returncode == 0, proc.stderr[-2000:]
    changed = subprocess.run(
        ["git", "status", "--porcelain", "--", "data", "dvc.lock"],
        cwd=clone,
        capture_output=True,
        text=True,
    ).stdout
    assert changed == "", f"the {name} rendering differs from the committed one:\n{changed[:2000]}"
    status = _dvc(clone, "status")
    assert status.returncode == 0 and "up to date" in status.stdout, status.stdout[-2000:]


def test_a_fresh_clone_reads_clean(tmp_path):
    """Before anything runs, DVC says every stage is up to date and a dry repro has nothing
    to do: the data, HHA, nets and results are all committed."""
    clone = _clone(tmp_path)
    status = _dvc(clone, "status")
    assert status.returncode == 0, status.stderr[-2000:]
    assert status.stdout.strip() == "Data and pipelines are up to date.", status.stdout[-2000:]
    dry = _dvc(clone, "repro", "--dry")
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert "Running stage" not in dry.stdout, dry.stdout[-2000:]
