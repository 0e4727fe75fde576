"""The paper's five metrics (docs/facts.md §3) over a fixed threshold grid, streamed frame by frame.

Each frame adds to three histograms over the grid's bins: trip pixels, other pixels, and
objects (by the highest probability inside each object's mask). A pixel is predicted trip
at threshold t when its probability is >= t, so reverse cumulative sums give TP and FP at
every threshold at once, and an object counts as detected at every threshold up to its
highest probability. Memory does not grow with the number of frames; every value equals the
direct computation at that threshold exactly (integer counts).

Folds: `average` takes the mean of each metric's curve over folds at every threshold; the
Table I operating point is then the threshold with the highest fold-averaged F1, and each
metric there is the mean of the folds' values at that same threshold.

Conventions where a ratio is 0/0: precision 1 (nothing predicted), recall, F1, trip IoU and
object detection 0.
"""

from __future__ import annotations

import numpy as np

GRID_STEPS = 1000
THRESHOLDS = np.arange(GRID_STEPS + 1) / GRID_STEPS  # 0, 0.001, ..., 1 (each correctly rounded)
METRICS = ("precision", "recall", "f1", "trip_iou", "trip_obj_det")


def threshold_index(prob: np.ndarray) -> np.ndarray:
    """For each probability in [0, 1], the largest i with THRESHOLDS[i] <= p."""
    prob = np.asarray(prob)
    x = prob.astype(np.float32, copy=False) * np.float32(GRID_STEPS)
    i = x.astype(np.int32)  # truncation is floor for p >= 0
    np.clip(i, 0, GRID_STEPS, out=i)
    # Float32 rounding can only put p * 1000 on the wrong side of an integer when it lies
    # next to one; settle those few against the grid's float64 values, so the index agrees
    # with `p >= t` exactly.
    x -= i
    near = np.flatnonzero((x < 1e-3) | (x > 1 - 1e-3))
    if near.size:
        p, j = prob.ravel()[near].astype(np.float64), i.ravel()[near]
        j -= THRESHOLDS[j] > p
        j += (j < GRID_STEPS) & (THRESHOLDS[np.minimum(j + 1, GRID_STEPS)] <= p)
        i.ravel()[near] = j
    return i


def object_pixels(objects) -> list[np.ndarray]:
    """Flat pixel indices of each object: masks (N x H x W) or already a list of indices.
    Indices are far smaller than masks; keep them for frames that are scored many times."""
    if isinstance(objects, list):
        return objects
    return [np.flatnonzero(mask) for mask in np.asarray(objects, dtype=bool)]


class Scores:
    """Threshold histograms of one set of frames (a fold's test floor)."""

    def __init__(self):
        n = len(THRESHOLDS)
        self.pixels = np.zeros((n, 2), np.int64)  # [:, 0] other pixels, [:, 1] trip pixels
        self.objects = np.zeros(n, np.int64)
        self.n_objects = 0
        self.n_frames = 0

    def add(self, prob: np.ndarray, labels: np.ndarray, objects: np.ndarray | None = None):
        """One frame: trip probabilities, 0/1 labels (H x W), and the objects as masks
        (N x H x W) or flat pixel indices (`object_pixels`)."""
        if prob.shape != labels.shape:
            raise ValueError(f"prediction {prob.shape} and labels {labels.shape} differ")
        idx = threshold_index(np.ascontiguousarray(prob))
        trip = np.ascontiguousarray(labels, dtype=bool)
        self.pixels += np.bincount((2 * idx + trip).ravel(), minlength=2 * len(THRESHOLDS)).reshape(
            -1, 2
        )
        if objects is not None and len(objects):
            flat = idx.ravel()
            best = [flat[pixels].max() for pixels in object_pixels(objects) if pixels.size]
            self.objects += np.bincount(best, minlength=len(THRESHOLDS))
            self.n_objects += len(best)
        self.n_frames += 1
        return self

    def curves(self) -> dict[str, np.ndarray]:
        return curves_of(self.pixels, self.objects, self.n_objects)

    def __iadd__(self, other: Scores) -> Scores:
        self.pixels += other.pixels
        self.objects += other.objects
        self.n_objects += other.n_objects
        self.n_frames += other.n_frames
        return self


def curves_of(pixels: np.ndarray, objects: np.ndarray, n_objects) -> dict[str, np.ndarray]:
    """The metric curves of histograms over the grid: `pixels` (... x T x 2, other and trip
    pixels per bin), `objects` (... x T) and `n_objects` (...). Leading axes are a batch
    (the bootstrap's resamples); without them this is one set of frames."""
    above = np.flip(np.flip(pixels, -2).cumsum(axis=-2), -2)  # counts with p >= t
    fp, tp = above[..., 0], above[..., 1]
    positives = pixels[..., 1].sum(axis=-1, keepdims=True)
    fn = positives - tp
    detected = np.flip(np.flip(objects, -1).cumsum(axis=-1), -1)
    precision = _ratio(tp, tp + fp, empty=1.0)
    recall = _ratio(tp, np.broadcast_to(positives, tp.shape))
    n_obj = np.broadcast_to(np.asarray(n_objects)[..., None], detected.shape)
    return {
        "threshold": THRESHOLDS.copy(),
        "precision": precision,
        "recall": recall,
        "f1": _ratio(2 * precision * recall, precision + recall),
        "trip_iou": _ratio(tp, tp + fp + fn),
        "trip_obj_det": _ratio(detected, n_obj),
    }


def frame_stats(frames: list[Scores]) -> dict[str, np.ndarray]:
    """Each frame's sufficient statistics (pixel and object histograms over the grid), from
    which any resample of the frames is scored exactly (`scores_of`)."""
    return {
        "pixels": np.stack([f.pixels for f in frames]).astype(np.int32),  # F x T x 2
        "objects": np.stack([f.objects for f in frames]).astype(np.int32),  # F x T
        "n_objects": np.array([f.n_objects for f in frames], np.int32),
    }


def scores_of(stats: dict[str, np.ndarray], weights: np.ndarray | None = None) -> Scores:
    """The Scores of the frames in `stats`, each counted `weights[i]` times (a resample)."""
    w = np.ones(len(stats["n_objects"]), np.int64) if weights is None else np.asarray(weights)
    out = Scores()
    out.pixels = np.tensordot(w, stats["pixels"].astype(np.int64), axes=1)
    out.objects = w @ stats["objects"].astype(np.int64)
    out.n_objects = int(w @ stats["n_objects"].astype(np.int64))
    out.n_frames = int(w.sum())
    return out


def _ratio(num, den, empty: float = 0.0) -> np.ndarray:
    num, den = np.asarray(num, np.float64), np.asarray(den, np.float64)
    out = np.full(num.shape, empty)
    np.divide(num, den, out=out, where=den > 0)
    return out


# MLflow holds these metrics in percent, as the paper's tables, the console and the report give
# them, and its runs say so in this tag (stores from before the tag hold fractions).
UNIT_TAG = "metric_unit"


def in_percent(values: dict) -> dict:
    """`values` with every quality metric in percent: `<m>`, `<m>_at_0.5`, `<m>.<fold>` and
    `trivial_<m>` for m in METRICS (arrays too); thresholds, losses and times as they are."""

    def is_metric(key: str) -> bool:
        return key.removeprefix("trivial_").removesuffix("_at_0.5").split(".")[0] in METRICS

    return {k: 100 * v if is_metric(k) else v for k, v in values.items()}


def point(curves: dict[str, np.ndarray], i: int) -> dict[str, float]:
    return {"threshold": float(curves["threshold"][i])} | {m: float(curves[m][i]) for m in METRICS}


def operating_points(curves: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """The max-F1 point (lowest such threshold on ties) and the point at 0.5."""
    best = int(np.argmax(curves["f1"]))
    half = int(np.searchsorted(curves["threshold"], 0.5))
    return {"max_f1": point(curves, best), "at_0.5": point(curves, half)}


def average(folds: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Mean of each curve over folds; they share THRESHOLDS, so this is an array mean."""
    if not folds:
        raise ValueError("no fold curves to average")
    for c in folds:
        if not np.array_equal(c["threshold"], folds[0]["threshold"]):
            raise ValueError("fold curves are on different threshold grids")
    return {"threshold": folds[0]["threshold"].copy()} | {
        m: np.mean([c[m] for c in folds], axis=0) for m in METRICS
    }


def summary(curves: dict[str, np.ndarray]) -> dict:
    """The `evaluate --json` shape: operating points and the curves as lists."""
    return operating_points(curves) | {"curves": {k: v.tolist() for k, v in curves.items()}}
