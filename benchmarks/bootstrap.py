"""Time the report's bootstrap (1000 resamples, every approach of Tables I and II) against the
direct way of resampling (re-scoring the resampled frames' probability maps with `Scores.add`),
on frames of the cpu profile's size (270 x 480) and the twin's fold sizes.

    python benchmarks/bootstrap.py [--resamples 1000] [--direct 10]

The direct baseline is run for `--direct` resamples of one approach and scaled up, since its
full run would take hours; both use the same draws, and their values are checked equal.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from trip_exp.report import evidence
from trip_exp.scoring.metrics import METRICS, Scores, average, frame_stats, operating_points

FOLDS = {"ground": 30, "2nd": 32, "4th": 40, "7th": 16}
SIZE = (270, 480)
TABLE1, TABLE2 = 11, 3


def frames(rng, n):
    out = []
    for _ in range(n):
        labels = np.zeros(SIZE, np.uint8)
        masks = []
        for _ in range(5):
            y, x = rng.integers(0, SIZE[0] - 20), rng.integers(0, SIZE[1] - 30)
            m = np.zeros(SIZE, bool)
            m[y : y + 15, x : x + 25] = True
            labels[m] = 1
            masks.append(np.flatnonzero(m))
        prob = np.clip(0.6 * labels + 0.5 * rng.random(SIZE), 0, 1).astype(np.float32)
        out.append((prob, labels, masks))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--resamples", type=int, default=1000)
    parser.add_argument("--direct", type=int, default=10)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    data = {name: frames(rng, n) for name, n in FOLDS.items()}
    folds = evidence.Folds(
        {
            name: frame_stats([Scores().add(p, lab, m) for p, lab, m in fr])
            | {"frames": np.array([f"{name}/{i}" for i in range(len(fr))])}
            for name, fr in data.items()
        }
    )
    table2 = evidence.Folds({"ground": folds.folds["ground"]})

    start = time.perf_counter()
    w1 = evidence.draws(folds, args.resamples)
    w2 = evidence.draws(table2, args.resamples)
    for _ in range(TABLE1):
        evidence.cell_intervals(folds, w1)
    for _ in range(TABLE2):
        evidence.cell_intervals(table2, w2)
    fast = time.perf_counter() - start
    fast_values = evidence.points(folds, w1)

    start = time.perf_counter()
    for b in range(args.direct):
        curves = []
        for name in sorted(data):
            s = Scores()
            for i, count in enumerate(w1[name][b]):
                for _ in range(count):
                    s.add(*data[name][i])
            curves.append(s.curves())
        slow = operating_points(average(curves))["max_f1"]
        for m in METRICS:
            assert abs(slow[m] - fast_values[m][b]) < 1e-12, (b, m)
    per_resample = (time.perf_counter() - start) / args.direct
    direct = per_resample * args.resamples * (TABLE1 + TABLE2 * 30 / sum(FOLDS.values()))

    print(
        f"{TABLE1} + {TABLE2} approaches, {args.resamples} resamples, {sum(FOLDS.values())} frames"
    )
    print(f"  sufficient statistics (trip_exp.report.evidence): {fast:.2f} s")
    print(f"  direct re-scoring of the maps ({args.direct} resamples, scaled): {direct:.0f} s")
    print(f"  speed-up: {direct / fast:.0f}x; the {args.direct} resamples agree exactly")


if __name__ == "__main__":
    main()
