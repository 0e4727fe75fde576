"""Evidence: a 95 % interval for every table cell over training seeds and test frames, and
the paper's claims as verdicts with known error rates (docs/evidence.md).

Every fold run logs its test frames' sufficient statistics (`frame_stats.npz`: each frame's
pixel and object histograms over the threshold grid). A table cell is the mean over the
approach's seeds of each seed's max-F1 point (its fold-averaged curves on all test frames).
Its interval is a t interval over two variance components with Satterthwaite's degrees of
freedom (`intervals`): the seeds' (their sample variance over n) and the frames' (the
bootstrap variance of the seed mean over frame resamples, stratified by fold, every seed's
run scored on the same resampled frames; the same draws for every approach of a table, so a
claim's difference is paired). With one seed only the frames' part is measured, and the
report says that seed variance is not measured.

The claims' verdicts are in `verdicts`: seeds paired by index, supported / contradicted /
equivalent / inconclusive / withheld, each with its error rate.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from trip_exp.scoring.metrics import METRICS, THRESHOLDS, _ratio

from . import intervals as maths  # the interval maths
from .intervals import Estimate, stream_of  # noqa: F401
from .verdicts import (  # noqa: F401  (the public API: the claims' verdicts live there)
    MARGIN,
    Verdict,
    band,
    claim_names,
    judge,
    load_claims,
    mdd_at,
)

# 10 000 resamples a block: the ends' Monte Carlo error is below 0.05 point on Table I's sizes
# (measured, docs/evidence.md); each Verdict and cell carries its own (`mc_error`).
RESAMPLES = 10_000
MC_TARGET = 0.05  # the report draws more resamples until every cell's ends are this close
MAX_RESAMPLES = 100_000  # ... or this many are drawn
CLUSTER = 1  # frames per resampling unit (`intervals.units`): 1, every frame its own unit
LEVEL = maths.LEVEL
CHUNK = 1000  # resamples scored at once: bounds the memory of `points`
TRIVIAL = "trivial_f1"
THRESHOLD = "threshold"
# An approach learned when its F1's interval, as a multiple of the trivial predictor's F1,
# lies above this. Not 1: the max-F1 threshold is chosen on the test frames and includes 0,
# so even noise scores at least the trivial F1, and a little more.
LEARNED_RATIO = 1.5


@dataclass
class Folds:
    """One approach's per-frame statistics: fold name -> arrays of `metrics.frame_stats`,
    with `frames` naming the test frames in order (`<sequence>/<stem>`)."""

    folds: dict[str, dict[str, np.ndarray]]

    def frames(self) -> dict[str, list[str]]:
        return {k: [str(x) for x in v["frames"]] for k, v in self.folds.items()}

    def units(self, cluster: int = CLUSTER) -> dict[str, np.ndarray]:
        """Per fold, each test frame's resampling unit (`intervals.units`)."""
        out = {}
        for name, stats in self.folds.items():
            n = len(stats["n_objects"])
            names = [str(x) for x in stats["frames"]] if "frames" in stats else [""] * n
            out[name] = maths.units(names, cluster)
        return out

    def n_units(self, cluster: int = CLUSTER) -> int:
        return sum(int(u.max()) + 1 for u in self.units(cluster).values() if len(u))


def draws(
    folds: Folds, resamples: int = RESAMPLES, seed: int = 0, cluster: int = CLUSTER
) -> dict[str, np.ndarray]:
    """Per fold, `resamples` x frames counts: each row one resample of the fold's units with
    replacement (each frame counted as often as its unit is drawn)."""
    rng = np.random.default_rng(seed)
    out = {}
    unit_of = folds.units(cluster)
    for name in sorted(folds.folds):
        u = int(unit_of[name].max()) + 1
        counts = rng.multinomial(u, np.full(u, 1.0 / u), size=resamples)
        out[name] = counts[:, unit_of[name]]
    return out


def identity(folds: Folds) -> dict[str, np.ndarray]:
    """The draw that takes every frame once: the point estimate."""
    return {k: np.ones((1, len(v["n_objects"])), np.int64) for k, v in folds.folds.items()}


def _cumulated(stats: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    """A fold's per-frame counts at or above every threshold (float64, exact integers; F x T):
    other pixels, trip pixels, detected objects; and per frame its trip pixels and objects.
    A resample's TP and FP curves are then one matrix product each."""
    pixels = stats["pixels"].astype(np.float64)  # F x T x 2
    above = np.flip(np.flip(pixels, 1).cumsum(axis=1), 1)
    detected = np.flip(np.flip(stats["objects"].astype(np.float64), 1).cumsum(axis=1), 1)
    fp, tp = np.ascontiguousarray(above[..., 0]), np.ascontiguousarray(above[..., 1])
    return fp, tp, detected, pixels[:, :, 1].sum(axis=1), stats["n_objects"].astype(float)


def points(folds: Folds, weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each metric (a fraction) at the max-F1 threshold of the fold-averaged curves, one value
    per resample (row of `weights`); `THRESHOLD`, that threshold; `TRIVIAL`, the
    everything-is-trip predictor's F1. The same numbers as `metrics.curves_of` on the
    resampled histograms, bit for bit."""
    cum = {name: _cumulated(stats) for name, stats in folds.folds.items()}
    n = len(next(iter(weights.values())))
    parts = [
        _points(cum, {k: w[s : s + CHUNK] for k, w in weights.items()}) for s in range(0, n, CHUNK)
    ]
    return {m: np.concatenate([p[m] for p in parts]) for m in parts[0]}


def _quotient(num: np.ndarray, den: np.ndarray, empty: float, out=None) -> np.ndarray:
    """num / den, `empty` where den is 0 (num is then 0 too): `metrics._ratio`'s values."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.divide(num, den, out=out)
    np.copyto(q, empty, where=den == 0)
    return q


def _points(cum: dict, weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    f1_mean, per_fold = None, []
    for name, (fp_cum, tp_cum, detected, positives, n_objects) in cum.items():
        w = weights[name].astype(np.float64)
        tp, fp, pos = w @ tp_cum, w @ fp_cum, (w @ positives)[:, None]
        precision, recall = _quotient(tp, tp + fp, 1.0), _quotient(tp, pos, 0.0)
        f1 = 2 * precision  # (2 p) r is 2 (p r) exactly: `curves_of`'s F1, in place
        f1 *= recall
        _quotient(f1, precision + recall, 0.0, out=f1)
        f1 /= len(cum)
        f1_mean = f1 if f1_mean is None else np.add(f1_mean, f1, out=f1_mean)
        per_fold.append((tp, fp, pos[:, 0], precision, recall, w @ detected, w @ n_objects))
    best = np.argmax(f1_mean, axis=1)  # first maximum: the lowest such threshold
    rows = np.arange(len(best))
    out = dict.fromkeys(METRICS, 0.0)
    for tp, fp, pos, precision, recall, detected, n_objects in per_fold:
        t, f = tp[rows, best], fp[rows, best]
        values = {
            "precision": precision[rows, best],
            "recall": recall[rows, best],
            "trip_iou": _ratio(t, t + f + (pos - t)),
            "trip_obj_det": _ratio(detected[rows, best], n_objects),
        }
        for m, x in values.items():
            out[m] = out[m] + x / len(cum)
    out["f1"] = f1_mean[rows, best]  # 0 + f1_1 / k + f1_2 / k ...: the folds' mean, in order
    out[THRESHOLD] = THRESHOLDS[best]  # the max-F1 threshold itself
    out[TRIVIAL] = f1_mean[:, 0]  # threshold 0: every pixel trip, the trivial predictor
    return out


def check_paired(stats: dict[str, list[Folds]]) -> None:
    """Paired differences need the same test frames, in the same order, in every approach
    (and every seed's run of it)."""
    keys = list(stats)
    first = stats[keys[0]][0].frames()
    for k in keys:
        if any(f.frames() != first for f in stats[k]):
            raise ValueError(
                f"{k} and {keys[0]} were tested on different frames: their runs come from "
                "different data or folds, so they cannot be compared frame by frame"
            )


@dataclass
class TableValues:
    """One table's approaches on shared frame draws, percent. `per_seed`: approach -> one
    point dict per seed (seed order: the rows' seeds, sorted); `seed_resampled`: approach ->
    metric -> (seeds x resamples), each seed's run on each frame resample; `point`: the seed
    mean; `resampled`: the seed mean per resample (seeds fixed); `ci`: approach -> metric ->
    `Estimate` (its `interval()` is the cell's); `learned`: approach -> whether it beat the
    trivial predictor; `n_units`, `n_folds`: the frames' resampling design."""

    point: dict
    resampled: dict
    per_seed: dict
    learned: dict
    seed_resampled: dict
    ci: dict
    n_units: int
    n_folds: int

    @property
    def resamples(self) -> int:
        first = next(iter(self.seed_resampled.values()))
        return int(next(iter(first.values())).shape[1])

    @property
    def mc_error(self) -> float:
        """The largest Monte Carlo error of any cell's interval ends (points)."""
        errors = [e.mc_error for c in self.ci.values() for e in c.values()]
        return max((x for x in errors if not math.isnan(x)), default=0.0)


def make_values(per_seed: dict, seed_resampled: dict, n_units: int, n_folds: int) -> TableValues:
    """`TableValues` from each approach's per-seed points and per-seed resampled values."""
    point = {
        k: {m: float(np.mean([p[m] for p in ps])) for m in ps[0]} for k, ps in per_seed.items()
    }
    resampled = {k: {m: v.mean(axis=0) for m, v in r.items()} for k, r in seed_resampled.items()}
    ci = {
        k: {
            m: maths.estimate([p[m] for p in per_seed[k]], resampled[k][m], n_units, n_folds)
            for m in METRICS
        }
        for k in per_seed
    }
    learned_of = {k: learned(per_seed[k], seed_resampled[k], n_units, n_folds) for k in per_seed}
    return TableValues(point, resampled, per_seed, learned_of, seed_resampled, ci, n_units, n_folds)


def learned_estimate(per_seed: list[dict], seed_resampled: dict, n_units: int, n_folds: int):
    """The F1 as a multiple of the trivial predictor's: per seed, and per frame resample."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.nan_to_num(seed_resampled["f1"] / seed_resampled[TRIVIAL], nan=0.0)
        each = [p["f1"] / p[TRIVIAL] if p[TRIVIAL] else 0.0 for p in per_seed]
    return maths.estimate(each, ratio.mean(axis=0), n_units, n_folds)


def learned(per_seed: list[dict], seed_resampled: dict, n_units: int, n_folds: int) -> bool:
    """Whether an approach's F1 is clearly above the everything-is-trip predictor's: the 95 %
    interval of its F1 / the trivial F1 lies above `LEARNED_RATIO`. True where the trivial
    predictor's F1 is not known."""
    if TRIVIAL not in seed_resampled:
        return True
    ratio = learned_estimate(per_seed, seed_resampled, n_units, n_folds)
    return ratio.interval()[0] > LEARNED_RATIO


def table_values(
    have: dict[str, list[Folds]],
    resamples: int = RESAMPLES,
    seed: int = 0,
    cluster: int = CLUSTER,
    mc_target: float | None = None,
    max_resamples: int = MAX_RESAMPLES,
) -> TableValues:
    """Every approach of a table on the same frame draws (`draws`, `cluster` frames a unit).
    With `mc_target`, blocks of `resamples` more draws are added until every cell's ends have
    a Monte Carlo error of at most `mc_target` points (the error falls as 1 / sqrt(draws): as
    many blocks as that predicts, then again), or `max_resamples` are drawn."""
    check_paired(have)
    any_folds = next(iter(have.values()))[0]
    one = identity(any_folds)
    per_seed = {k: [seed_point(x, one) for x in have[k]] for k in sorted(have)}
    design = any_folds.n_units(cluster), len(any_folds.folds)
    blocks: list[dict] = []
    wanted, cap = 1, max(max_resamples // resamples, 1)
    while True:
        for block in range(len(blocks), wanted):
            w = draws(any_folds, resamples, [seed, block] if block else seed, cluster)
            with one_blas_thread():
                blocks.append({k: _seed_resampled(have[k], w) for k in per_seed})
        seed_res = {
            k: {m: np.concatenate([b[k][m] for b in blocks], axis=1) for m in blocks[0][k]}
            for k in per_seed
        }
        tv = make_values(per_seed, seed_res, *design)
        if mc_target is None or tv.mc_error <= mc_target or len(blocks) >= cap:
            return tv
        more = 1.1 * (tv.mc_error / mc_target) ** 2 if mc_target > 0 else cap
        wanted = max(min(math.ceil(len(blocks) * more), cap), len(blocks) + 1)


def one_blas_thread():
    """The resamples' matrix products on one BLAS thread: on shared cores two threads spin
    against each other (1.5-2x slower under the pipeline's load, measured; up to 20x)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # not installed: BLAS as it is
        return contextlib.nullcontext()
    return threadpool_limits(1)


def _seed_resampled(seeds: list[Folds], weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Metric -> (seeds x resamples) percent: each seed's run on each of the frames' draws."""
    runs = [points(x, weights) for x in seeds]
    return {m: 100 * np.stack([r[m] for r in runs]) for m in (*METRICS, TRIVIAL)}


def seed_point(folds: Folds, one: dict[str, np.ndarray]) -> dict[str, float]:
    """One seed's run on all its test frames: every metric in percent, and its threshold."""
    return {m: float(v[0] if m == THRESHOLD else 100 * v[0]) for m, v in points(folds, one).items()}


def cell_interval(e: Estimate) -> tuple[float, float]:
    """A cell's 95 % interval in percent, within the metric's range [0, 100] (the t interval
    can reach past it; cutting it there changes no coverage)."""
    lo, hi = e.interval()
    return max(lo, 0.0), min(hi, 100.0)


def cell_intervals(
    seeds: list[Folds] | Folds, weights: dict[str, np.ndarray], cluster: int = CLUSTER
) -> dict[str, tuple[float, float]]:
    """Percent 95 % intervals of every metric of one approach, on the frames' draw `weights`."""
    seeds = [seeds] if isinstance(seeds, Folds) else list(seeds)
    one = identity(seeds[0])
    per_seed = [seed_point(x, one) for x in seeds]
    runs = [points(x, weights) for x in seeds]
    res = {m: 100 * np.mean([r[m] for r in runs], axis=0) for m in METRICS}
    n_units, n_folds = seeds[0].n_units(cluster), len(seeds[0].folds)
    return {
        m: maths.estimate([p[m] for p in per_seed], res[m], n_units, n_folds).interval()
        for m in METRICS
    }


def evaluate_claims(
    claims: list[dict],
    paper: dict[str, dict[str, dict[str, float]]],
    stats: dict[str, dict[str, list[Folds]]],
    resamples: int = RESAMPLES,
    seed: int = 0,
    values: dict | None = None,
    cluster: int = CLUSTER,
) -> list[Verdict]:
    """`paper`: table -> approach -> metric -> percent; `stats`: table -> approach -> the
    Folds of each seed's run (approaches without a finished run left out). `values`:
    `table_values` already computed per table (the report's, for its intervals)."""
    values = dict(values or {})
    for table, have in stats.items():
        if table not in values and have:
            values[table] = table_values(have, resamples, seed, cluster)
    out = []
    for claim in claims:
        tv = values.get(claim["table"])
        table_paper = paper[claim["table"]]
        names = claim_names(claim, table_paper)
        if tv is None or not all(n in tv.point for n in names):
            out.append(judge(claim, table_paper, None))
            continue
        idle = [n for n in names if not tv.learned[n]]
        out.append(judge(claim, table_paper, tv, idle, seed=seed))
    return out


def fmt(x: float | None, digits: int = 1) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:+.{digits}f}"


__all__ = ["Estimate", "Folds", "TableValues", "Verdict", "evaluate_claims", "table_values"]
