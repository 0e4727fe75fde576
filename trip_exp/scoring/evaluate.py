"""``python -m trip_exp.scoring.evaluate PRED_DIR DATA_ROOT [--json]``: score saved predictions
of any model as the paper does.

PRED_DIR holds ``<sequence>/<colour file stem>.npy``: float trip probabilities in [0, 1] of the
frame's size, one per labelled frame of DATA_ROOT. All frames are scored together (one
confusion over the set, as the authors' code does for a fold). Imports stay light: no torch.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from trip_exp.data.layout import DataError, discover, png_size, read_labels

from .metrics import METRICS, Scores, operating_points, summary


def read_prediction(path: Path, shape: tuple[int, int]) -> np.ndarray:
    try:
        prob = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:  # EOFError: an empty file
        raise DataError(f"cannot read prediction {path}: {err or 'empty file'}") from None
    if prob.shape != shape:
        raise DataError(f"prediction {path} is {prob.shape}; its frame is {shape}")
    if prob.dtype.kind != "f":
        raise DataError(f"prediction {path} holds {prob.dtype}; need float probabilities")
    lo, hi = float(prob.min()), float(prob.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise DataError(f"prediction {path} contains NaN or infinite values")
    if lo < 0 or hi > 1:
        raise DataError(f"prediction {path} has values in [{lo:g}, {hi:g}], outside [0, 1]")
    return prob


def expected_files(pred_dir: Path, root: Path) -> list[tuple[Path, Path, Path]]:
    """(prediction, label file, colour file) triples; missing or extra predictions are one
    error."""
    pairs, expected = [], set()
    for seq in discover(root):
        for frame in seq.frames:
            if frame.label is None:
                continue
            pred = pred_dir / seq.name / f"{frame.stem}.npy"
            pairs.append((pred, frame.label, frame.colour))
            expected.add(pred)
    missing = [p for p, _, _ in pairs if not p.is_file()]
    if missing:
        shown = ", ".join(str(p) for p in missing[:3])
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise DataError(f"{len(missing)} prediction(s) missing: {shown}{more}")
    extra = sorted(set(pred_dir.glob("*/*.npy")) - expected)
    if extra:
        shown = ", ".join(str(p) for p in extra[:3])
        raise DataError(
            f"{len(extra)} prediction(s) without a labelled frame in {root}: {shown}"
            + (f" and {len(extra) - 3} more" if len(extra) > 3 else "")
        )
    return pairs


def evaluate(pred_dir: str | Path, root: str | Path) -> Scores:
    pred_dir, root = Path(pred_dir), Path(root)
    if not pred_dir.is_dir():
        raise DataError(f"prediction folder {pred_dir} does not exist")
    scores = Scores()
    for pred, label, colour in expected_files(pred_dir, root):
        labels, objects = read_labels(label)
        if labels.shape != (size := png_size(colour)):
            raise DataError(f"label file {label} is {labels.shape}; its frame {colour} is {size}")
        scores.add(read_prediction(pred, labels.shape), labels, objects)
    return scores


def format_table(points: dict) -> str:
    head = f"{'':<8}{'threshold':>10}" + "".join(f"{m:>14}" for m in METRICS)
    rows = [
        f"{name:<8}{p['threshold']:>10.3f}" + "".join(f"{100 * p[m]:>13.1f}%" for m in METRICS)
        for name, p in points.items()
    ]
    return "\n".join([head, *rows])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.scoring.evaluate", description=__doc__
    )
    parser.add_argument("pred_dir", type=Path)
    parser.add_argument("data_root", type=Path)
    parser.add_argument("--json", action="store_true", help="print the metrics and curves")
    args = parser.parse_args(argv)
    try:
        scores = evaluate(args.pred_dir, args.data_root)
    except DataError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    curves = scores.curves()
    if args.json:
        print(json.dumps(summary(curves)))
    else:
        print(f"{scores.n_frames} frames, {scores.n_objects} objects")
        print(format_table(operating_points(curves)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
