"""What pinning the kernels' SIMD level costs (trip_exp/kernels.py): seconds per fine-tuning
step of the cpu profile's colour net on the fast path, 1 thread, at the CPU's widest level
(`native`), at AVX2 without MKL's code-path pin (MKL's own pick: on an AMD CPU the same as
asking for its AVX2 branch, which only Intel CPUs run), and at the pipeline's level (AVX2 with
`MKL_CBWR=COMPATIBLE`, MKL's branch for every vendor), each in a fresh process, taking turns
for `--repeats` rounds; the best round of each, and its worst as spread. The step is
`benchmarks/train.py`'s worker.

    python benchmarks/kernels.py              # about 1 minute on 2 cores
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from trip_exp import kernels  # noqa: E402
from trip_exp.tracking.environment import cpu  # noqa: E402

WORKER = [sys.executable, str(Path(__file__).with_name("train.py")), "--worker"]
AVX2_NO_CBWR = {k: v for k, v in kernels.PINS["avx2"].items() if k != "MKL_CBWR"}
LEVELS = {
    "native": {kernels.VARIABLE: "native"},
    "avx2, MKL's own path": AVX2_NO_CBWR | {kernels.VARIABLE: "native"},
    "avx2 + MKL_CBWR (pipeline)": kernels.PINS["avx2"] | {kernels.VARIABLE: "native"},
}


def step_seconds(variables: dict) -> float:
    base = {k: v for k, v in os.environ.items() if k not in kernels.PINS["avx2"]}
    cmd = WORKER + ["cpu", "fast_path", "1", "cpu"]
    out = subprocess.run(cmd, env=base | variables, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["seconds"]


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    mine = cpu()
    print(f"cpu: {mine['model']} ({mine['isa']}), {os.cpu_count()} cores; fast path, 1 thread")
    times: dict[str, list[float]] = {name: [] for name in LEVELS}
    for _ in range(args.repeats):
        for name, variables in LEVELS.items():
            times[name].append(step_seconds(variables))
    base = min(times["native"])
    for name, ts in times.items():
        best = min(ts)
        print(
            f"  {name:<28} {best * 1e3:6.1f} ms/step  x{best / base:4.2f} of native"
            f"  (spread +{(max(ts) / best - 1) * 100:.0f} %)"
        )


if __name__ == "__main__":
    main()
