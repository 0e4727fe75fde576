"""Evidence: 95 % bootstrap intervals for every table cell, and the paper's claims as verdicts.

Every fold run logs its test frames' sufficient statistics (`frame_stats.npz`: each frame's
pixel and object histograms over the threshold grid). One resample draws each fold's test
frames with replacement (stratified by fold), rebuilds every fold's curves exactly from the
histograms, averages them over the folds and re-chooses the max-F1 threshold, as the tables
do; the interval of a metric is the 2.5 and 97.5 percentiles over the resamples. No
retraining: the intervals say how much the numbers move with the choice of test frames, not
with the seed. The same draws serve every approach of a table (they share the test frames),
so a claim's difference between two approaches is a paired bootstrap.

Verdicts (`claims.yaml` lists the claims): supported when the difference's interval lies above
0 (for `approx`, above 0 and containing the paper's value), contradicted when it lies below 0
(for `approx`, below 0 or not containing the paper's value), inconclusive otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .metrics import METRICS, curves_of

CLAIMS_FILE = Path(__file__).with_name("claims.yaml")
RESAMPLES = 1000
LEVEL = 0.95


@dataclass
class Folds:
    """One approach's per-frame statistics: fold name -> arrays of `metrics.frame_stats`,
    with `frames` naming the test frames in order."""

    folds: dict[str, dict[str, np.ndarray]]

    def frames(self) -> dict[str, list[str]]:
        return {k: [str(x) for x in v["frames"]] for k, v in self.folds.items()}


def draws(folds: Folds, resamples: int = RESAMPLES, seed: int = 0) -> dict[str, np.ndarray]:
    """Per fold, `resamples` x frames counts: each row one resample with replacement."""
    rng = np.random.default_rng(seed)
    out = {}
    for name in sorted(folds.folds):
        n = len(folds.folds[name]["n_objects"])
        out[name] = rng.multinomial(n, np.full(n, 1.0 / n), size=resamples)
    return out


def identity(folds: Folds) -> dict[str, np.ndarray]:
    """The draw that takes every frame once: the point estimate."""
    return {k: np.ones((1, len(v["n_objects"])), np.int64) for k, v in folds.folds.items()}


def points(folds: Folds, weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each metric (a fraction) at the max-F1 threshold of the fold-averaged curves, one value
    per resample."""
    mean: dict[str, np.ndarray] = {}
    for name, stats in folds.folds.items():
        w = weights[name].astype(np.int64)
        curves = curves_of(
            np.tensordot(w, stats["pixels"].astype(np.int64), axes=1),
            w @ stats["objects"].astype(np.int64),
            w @ stats["n_objects"].astype(np.int64),
        )
        for m in METRICS:
            mean[m] = mean.get(m, 0) + curves[m] / len(folds.folds)
    best = np.argmax(mean["f1"], axis=1)  # first maximum: the lowest such threshold
    rows = np.arange(len(best))
    return {m: mean[m][rows, best] for m in METRICS}


def pooled_points(seeds: list[Folds], weights: dict[str, np.ndarray], seed: int = 0):
    """`points` over seeds x frames: each resample takes one seed's run at random, then the
    frames' draw. With one seed this is `points`."""
    per_seed = [points(f, weights) for f in seeds]
    if len(per_seed) == 1:
        return per_seed[0]
    n = len(next(iter(weights.values())))
    pick = np.random.default_rng([seed, 1]).integers(len(per_seed), size=n)
    rows = np.arange(n)
    return {m: np.stack([p[m] for p in per_seed])[pick, rows] for m in METRICS}


def interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


def intervals(seeds: list[Folds], weights: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """Percent intervals of every metric, over frames (and seeds, when there are several)."""
    values = pooled_points(seeds, weights)
    return {m: tuple(100 * v for v in interval(values[m])) for m in METRICS}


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


# --- claims ----------------------------------------------------------------------------------


def load_claims(path: Path = CLAIMS_FILE) -> list[dict]:
    import yaml

    claims = yaml.safe_load(Path(path).read_text())["claims"]
    for c in claims:
        if c["kind"] not in ("greater", "approx", "mean_greater", "wins"):
            raise ValueError(f"{path}: claim {c['id']} has unknown kind {c['kind']!r}")
    return claims


def _as_list(x) -> list[str]:
    return [x] if isinstance(x, str) else list(x)


def difference(claim: dict, values: dict[str, dict[str, np.ndarray]], metric: str) -> np.ndarray:
    """The claim's difference in percentage points, one per resample (or a scalar for
    the paper's numbers), for `metric`."""
    a, b = _as_list(claim["a"]), _as_list(claim["b"])
    if claim["kind"] == "mean_greater":
        return np.mean(
            [values[x][metric] - values[y][metric] for x, y in zip(a, b, strict=True)], 0
        )
    best_b = np.max([values[y][metric] for y in b], axis=0)
    return values[a[0]][metric] - best_b


@dataclass
class Verdict:
    claim: dict
    paper: float
    ours: float | None = None
    low: float | None = None
    high: float | None = None
    verdict: str = "not run"
    detail: str = ""
    per_metric: dict = field(default_factory=dict)


def judge(claim: dict, paper: dict, point: dict | None, resampled: dict | None) -> Verdict:
    """`paper`, `point`: approach -> metric -> percent (scalars); `resampled`: the same with
    one value per resample. None when an approach of the claim has no run."""
    if claim["kind"] == "wins":
        return _judge_wins(claim, paper, point, resampled)
    metric = claim["metric"]
    v = Verdict(claim, float(difference(claim, paper, metric)))
    if point is None:
        return v
    v.ours = float(difference(claim, point, metric))
    v.low, v.high = interval(difference(claim, resampled, metric))
    if claim["kind"] == "approx":
        inside = v.low <= claim["value"] <= v.high
        if v.low > 0 and inside:
            v.verdict = "supported"
        elif v.high < 0 or not inside:
            v.verdict = "contradicted"
        else:
            v.verdict = "inconclusive"
    else:
        v.verdict = "supported" if v.low > 0 else "contradicted" if v.high < 0 else "inconclusive"
    return v


def _judge_wins(claim, paper, point, resampled) -> Verdict:
    a, b = claim["a"], _as_list(claim["b"])[0]
    need = int(claim["count"])
    v = Verdict(claim, float(sum(paper[a][m] > paper[b][m] for m in METRICS)))
    if point is None:
        return v
    wins = losses = 0
    for m in METRICS:
        lo, hi = interval(resampled[a][m] - resampled[b][m])
        v.per_metric[m] = (float(point[a][m] - point[b][m]), lo, hi)
        wins += lo > 0
        losses += hi < 0
    v.ours = float(sum(point[a][m] > point[b][m] for m in METRICS))
    v.low, v.high = float(wins), float(len(METRICS) - losses)
    v.detail = f"clear wins {wins}, clear losses {losses} of {len(METRICS)}"
    v.verdict = (
        "supported"
        if wins >= need
        else "contradicted"
        if len(METRICS) - losses < need
        else "inconclusive"
    )
    return v


def table_values(have: dict[str, list[Folds]], resamples: int = RESAMPLES, seed: int = 0):
    """One table's approaches on shared draws: (point values, resampled values), each
    approach -> metric -> percent (resampled: one value per resample)."""
    check_paired(have)
    any_folds = next(iter(have.values()))[0]
    w, one = draws(any_folds, resamples, seed), identity(any_folds)
    res = {k: _percent(pooled_points(f, w, seed)) for k, f in have.items()}
    pt = {
        k: {m: float(np.mean([100 * points(x, one)[m][0] for x in f])) for m in METRICS}
        for k, f in have.items()
    }
    return pt, res


def evaluate_claims(
    claims: list[dict],
    paper: dict[str, dict[str, dict[str, float]]],
    stats: dict[str, dict[str, list[Folds]]],
    resamples: int = RESAMPLES,
    seed: int = 0,
    values: dict | None = None,
) -> list[Verdict]:
    """`paper`: table -> approach -> metric -> percent; `stats`: table -> approach -> the
    Folds of each seed's run (approaches without a finished run left out). With several
    seeds an approach's value is their mean, and its resamples draw seeds too. `values`:
    `table_values` already computed per table (the report's, for its intervals)."""
    values = dict(values or {})
    for table, have in stats.items():
        if table not in values:
            values[table] = table_values(have, resamples, seed) if have else ({}, {})
    out = []
    for claim in claims:
        pt, res = values.get(claim["table"], ({}, {}))
        names = _as_list(claim["a"]) + _as_list(claim["b"])
        complete = all(n in pt for n in names)
        table_paper = paper[claim["table"]]
        out.append(judge(claim, table_paper, pt if complete else None, res if complete else None))
    return out


def _percent(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {m: 100 * v for m, v in values.items()}


def fmt(x: float | None, digits: int = 1) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:+.{digits}f}"
