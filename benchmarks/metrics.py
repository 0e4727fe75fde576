"""Scoring speed: `python -m trip_exp.scoring.evaluate` against sklearn's precision_recall_curve.

Both score the same 30 frames of 540 x 960 on disk (the twin's ground floor, with made-up
predictions): first as two whole processes (start-up, loading and scoring; ours computes
every curve and object detection, sklearn only precision-recall), then the scoring alone,
in this process, on arrays already in memory. Targets (issue 5): 5x and 20x.

    python benchmarks/metrics.py [--repeat 3] [--work /tmp/trip_exp_bench_metrics]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from trip_exp.data.layout import discover, read_labels
from trip_exp.data.twin import TwinSpec, generate
from trip_exp.scoring.metrics import Scores

HERE = Path(__file__).resolve().parent


def prepare(work: Path) -> tuple[Path, Path]:
    """A data root holding only the ground floor (30 frames), and predictions for it."""
    root, preds = work / "ground", work / "pred"
    if (preds / "done-v2").is_file():
        return root, preds
    full = generate(TwinSpec(0, 540, 960, (30, 1, 1, 1)), work / "twin", force=True)
    root.mkdir(parents=True, exist_ok=True)
    ground = next(p for p in sorted(full.iterdir()) if "groundfloor" in p.name)
    if not (root / ground.name).exists():
        (root / ground.name).symlink_to(ground)
    rng = np.random.default_rng(0)
    for seq in discover(root):
        (preds / seq.name).mkdir(parents=True, exist_ok=True)
        for frame in seq.frames:
            labels, _ = read_labels(frame.label)
            noise = rng.random(labels.shape, dtype=np.float32)
            prob = np.clip(0.6 * labels + 0.5 * noise, 0, 1).astype(np.float32, order="C")
            np.save(preds / seq.name / f"{frame.stem}.npy", prob)
    (preds / "done-v2").write_text("")
    return root, preds


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--work", type=Path, default=Path("/tmp/trip_exp_bench_metrics"))
    args = parser.parse_args()
    root, preds = prepare(args.work)

    def run(*cmd):
        subprocess.run([sys.executable, *cmd], check=True, stdout=subprocess.DEVNULL)

    ours = best_of(
        args.repeat, lambda: run("-m", "trip_exp.scoring.evaluate", str(preds), str(root), "--json")
    )
    theirs = best_of(args.repeat, lambda: run(str(HERE / "sklearn_pr.py"), str(preds), str(root)))
    print(f"whole process, 30 frames 540x960 (best of {args.repeat}):")
    print(f"  trip_exp.scoring.evaluate (all curves + objects) {ours:7.2f} s")
    print(
        f"  sklearn precision_recall_curve           {theirs:7.2f} s"
        f"   ratio {theirs / ours:5.1f}x (target 5x)"
    )

    from sklearn.metrics import precision_recall_curve

    frames = []
    for seq in discover(root):
        for frame in seq.frames:
            labels, objects = read_labels(frame.label)
            frames.append((np.load(preds / seq.name / f"{frame.stem}.npy"), labels, objects))
    y = np.concatenate([lab.ravel() for _, lab, _ in frames])
    p = np.concatenate([prob.ravel() for prob, _, _ in frames])

    def ours_in_process():
        scores = Scores()
        for prob, labels, objects in frames:
            scores.add(prob, labels, objects)
        scores.curves()

    ours = best_of(args.repeat, ours_in_process)
    theirs = best_of(args.repeat, lambda: precision_recall_curve(y, p))
    print("scoring only, arrays in memory:")
    print(f"  Scores.add x 30 + curves                 {ours:7.3f} s")
    print(
        f"  precision_recall_curve                   {theirs:7.3f} s"
        f"   ratio {theirs / ours:5.1f}x (target 20x)"
    )


if __name__ == "__main__":
    main()
