"""Time the synthetic twin: the default data set (118 frames at 540 x 960) as the CLI writes
it, and the small profiles. Target: the default set in under 2 minutes on 2 cores.

    python benchmarks/synth.py [--jobs 2] [--quick]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time


def run(out: str, *args: str) -> float:
    start = time.perf_counter()
    cmd = [sys.executable, "-m", "trip_exp.data", "synth", "--out", out, *args]
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--quick", action="store_true", help="small profiles only")
    args = parser.parse_args()
    cases = [
        ("smoke profile (60x96, 20 frames)", ["--profile", "smoke"]),
        ("cpu profile (270x480, 118 frames)", ["--profile", "cpu"]),
    ]
    if not args.quick:
        cases.append(("default (540x960, 118 frames)", []))
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, extra) in enumerate(cases):
            took = run(os.path.join(tmp, str(i)), "--jobs", str(args.jobs), *extra)
            print(f"{name:<36} jobs={args.jobs}  {took:6.1f} s (whole process)")


if __name__ == "__main__":
    main()
