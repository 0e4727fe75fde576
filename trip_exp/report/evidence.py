"""Evidence: 95 % intervals for every table cell over seeds and test frames, and the paper's
claims as verdicts that hold only if they hold over both.

Every fold run logs its test frames' sufficient statistics (`frame_stats.npz`: each frame's
pixel and object histograms over the threshold grid). A table cell is the mean over the
approach's seeds of its max-F1 point. Its interval is a two-level bootstrap: each resample
draws the approach's seeds with replacement (independently per approach) and the test frames
with replacement (stratified by fold, the same draw for every approach of a table, so a
claim's difference is paired), rebuilds every fold's curves exactly from the histograms,
re-chooses the max-F1 threshold for each drawn seed's run and averages over the drawn seeds.
So the interval is the uncertainty of the seed mean, from both the training noise (seed) and
the choice of test frames. It is not the spread of one run, which the seeds' sd shows. With
one seed only the frames are resampled, and the report says that seed variance is not
measured.

Verdicts (`claims.yaml` lists the claims): supported when the difference's interval lies above
0 and it holds at every seed on its own (for `approx`, the interval lies inside the claim's
`band` of allowed differences, and every seed's difference too); contradicted when the
interval lies below 0 and no seed shows it (for `approx`, wholly outside the band and no seed
inside); inconclusive otherwise; withheld when an approach of the
claim did not learn (its F1 not clearly above the everything-is-trip predictor's: see
`learned`). Beside each: at how many seeds the difference is positive, and the probability of
improvement P(A > B) over all pairs of A's and B's seeds (ties count half).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trip_exp.scoring.metrics import METRICS, curves_of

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
    out = {m: mean[m][rows, best] for m in METRICS}
    out[TRIVIAL] = mean["f1"][:, 0]  # threshold 0: every pixel trip, the trivial predictor
    return out


TRIVIAL = "trivial_f1"
# An approach learned when its F1's interval lies above this multiple of the trivial
# predictor's F1 (paired, per resample). Not 1: the max-F1 threshold is chosen on the test
# frames and includes 0, so even noise scores at least the trivial F1, and a little more.
LEARNED_RATIO = 1.5


def learned(resampled: dict[str, np.ndarray]) -> bool:
    """Whether an approach's F1 is clearly above the everything-is-trip predictor's."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = resampled["f1"] / resampled[TRIVIAL]
    return interval(np.nan_to_num(ratio, nan=0.0))[0] > LEARNED_RATIO


def seed_draws(n_seeds: int, resamples: int, key=(0,)) -> np.ndarray:
    """resamples x n_seeds seed indices, each row one resample of the seeds with replacement."""
    return np.random.default_rng([*key, 1]).integers(n_seeds, size=(resamples, n_seeds))


def two_level_points(seeds: list[Folds], weights: dict[str, np.ndarray], key=(0,)):
    """`points` of the seed mean, per resample: the seeds drawn with replacement
    (`seed_draws`), each drawn seed's run scored on the frames' draw `weights`, averaged.
    With one seed this is `points`. `key` seeds the seeds' draw (one per approach)."""
    per_seed = [points(f, weights) for f in seeds]
    if len(per_seed) == 1:
        return per_seed[0]
    n = len(next(iter(weights.values())))
    pick = seed_draws(len(per_seed), n, key)
    rows = np.arange(n)[:, None]
    return {m: np.stack([p[m] for p in per_seed])[pick, rows].mean(axis=1) for m in per_seed[0]}


def interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


def intervals(seeds: list[Folds], weights: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """Percent intervals of every metric, over frames (and seeds, when there are several)."""
    values = two_level_points(seeds, weights)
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
        if c["kind"] == "approx" and len(c.get("band") or ()) != 2:
            raise ValueError(f"{path}: approx claim {c['id']} needs band: [low, high]")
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
    seeds: int = 0  # seeds of the claim's approaches (the fewest, when they differ)
    per_seed: list = field(default_factory=list)  # the difference at each seed on its own
    holds: int = 0  # seeds at which the claim holds on its own
    p_better: float | None = None  # P(A > B) over pairs of A's and B's seeds


def judge(
    claim: dict,
    paper: dict,
    point: dict | None,
    resampled: dict | None,
    per_seed: dict | None = None,
    not_learned: list[str] = (),
) -> Verdict:
    """`paper`, `point`: approach -> metric -> percent (scalars); `resampled`: the same with
    one value per resample; `per_seed`: approach -> one such dict per seed. None when an
    approach of the claim has no run. `not_learned`: the claim's approaches that did not
    learn, whose claim gets no verdict."""
    if claim["kind"] == "wins":
        v = _judge_wins(claim, paper, point, resampled)
    else:
        v = _judge_difference(claim, paper, point, resampled)
    if point is None:
        return v
    if per_seed is not None:
        _seed_support(v, claim, per_seed)
    if v.seeds and v.holds < v.seeds and v.verdict == "supported":
        v.verdict = "inconclusive"  # the interval says yes, but a seed on its own says no
    if v.verdict == "contradicted" and v.holds > 0:
        v.verdict = "inconclusive"
    if not_learned:
        v.verdict = "withheld"
        v.detail = "the nets did not learn: " + ", ".join(not_learned)
    return v


def _judge_difference(claim, paper, point, resampled) -> Verdict:
    metric = claim["metric"]
    v = Verdict(claim, float(difference(claim, paper, metric)))
    if point is None:
        return v
    v.ours = float(difference(claim, point, metric))
    v.low, v.high = interval(difference(claim, resampled, metric))
    if claim["kind"] == "approx":
        low, high = band(claim)
        if low < v.low and v.high <= high:
            v.verdict = "supported"
        elif v.high <= low or v.low > high:
            v.verdict = "contradicted"
        else:
            v.verdict = "inconclusive"
    else:
        v.verdict = "supported" if v.low > 0 else "contradicted" if v.high < 0 else "inconclusive"
    return v


def band(claim: dict) -> tuple[float, float]:
    """An `approx` claim's allowed differences (low, high]: `band` in claims.yaml."""
    if "band" not in claim:
        raise ValueError(f"claim {claim['id']}: an approx claim needs band: [low, high]")
    low, high = (float(x) for x in claim["band"])
    return low, high


def _seed_support(v: Verdict, claim: dict, per_seed: dict) -> None:
    """How many seeds show the claim on their own (A's seed i against B's seed i), and
    P(A > B) over every pair (A's seed i, B's seed j), ties counting half."""
    a, b = _as_list(claim["a"]), _as_list(claim["b"])
    n = min(len(per_seed[x]) for x in a + b)

    def margin(i: int, j: int) -> float:
        """The claim's difference (`wins`: metrics won beyond those needed, plus one half so
        that meeting the count is positive) for A's seed i against B's seed j."""
        values = {x: per_seed[x][i] for x in a} | {y: per_seed[y][j] for y in b}
        if claim["kind"] == "wins":
            wins = sum(values[a[0]][m] > values[b[0]][m] for m in METRICS)
            return wins - int(claim["count"]) + 0.5
        return float(difference(claim, values, claim["metric"]))

    margins = np.array([[margin(i, j) for j in range(n)] for i in range(n)])
    v.seeds = n
    if claim["kind"] == "approx":  # a seed holds it when its own difference is in the band
        low, high = band(claim)
        v.holds = int(((np.diag(margins) > low) & (np.diag(margins) <= high)).sum())
    else:
        v.holds = int((np.diag(margins) > 0).sum())
    v.p_better = float(np.mean((margins > 0) + 0.5 * (margins == 0)))
    if claim["kind"] != "wins":
        v.per_seed = [float(d) for d in np.diag(margins)]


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


@dataclass
class TableValues:
    """One table's approaches on shared draws, percent: `point` approach -> metric (the seed
    mean), `resampled` the same with one value per resample, `per_seed` approach -> one
    point dict per seed, `learned` approach -> whether it beat the trivial predictor."""

    point: dict
    resampled: dict
    per_seed: dict
    learned: dict


def stream_of(key: str) -> int:
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], "little")


def table_values(
    have: dict[str, list[Folds]], resamples: int = RESAMPLES, seed: int = 0
) -> TableValues:
    check_paired(have)
    any_folds = next(iter(have.values()))[0]
    w, one = draws(any_folds, resamples, seed), identity(any_folds)
    # Each approach draws its seeds from its own stream, named by its key: another row in the
    # table (an exploratory run) leaves every other row's interval as it was.
    res = {k: _percent(two_level_points(have[k], w, (seed, stream_of(k)))) for k in sorted(have)}
    per_seed = {
        k: [{m: float(100 * v[0]) for m, v in points(x, one).items()} for x in f]
        for k, f in have.items()
    }
    pt = {k: {m: float(np.mean([p[m] for p in ps])) for m in ps[0]} for k, ps in per_seed.items()}
    return TableValues(pt, res, per_seed, {k: learned(r) for k, r in res.items()})


def evaluate_claims(
    claims: list[dict],
    paper: dict[str, dict[str, dict[str, float]]],
    stats: dict[str, dict[str, list[Folds]]],
    resamples: int = RESAMPLES,
    seed: int = 0,
    values: dict | None = None,
) -> list[Verdict]:
    """`paper`: table -> approach -> metric -> percent; `stats`: table -> approach -> the
    Folds of each seed's run (approaches without a finished run left out). `values`:
    `table_values` already computed per table (the report's, for its intervals)."""
    values = dict(values or {})
    for table, have in stats.items():
        if table not in values and have:
            values[table] = table_values(have, resamples, seed)
    out = []
    for claim in claims:
        tv = values.get(claim["table"])
        table_paper = paper[claim["table"]]
        names = claim_names(claim, table_paper)
        if tv is None or not all(n in tv.point for n in names):
            out.append(judge(claim, table_paper, None, None))
            continue
        idle = [n for n in names if not tv.learned[n]]
        out.append(judge(claim, table_paper, tv.point, tv.resampled, tv.per_seed, idle))
    return out


def claim_names(claim: dict, table_paper: dict[str, dict[str, float]]) -> list[str]:
    """A claim's approaches, its "best of" set `b` included: rows the paper reports (its
    numbers are in `table_paper`). An exploratory row (other settings, an approach the paper
    has not) has NaN there: the paper compared none, so none may stand in its set."""
    names = _as_list(claim["a"]) + _as_list(claim["b"])
    unreported = [
        n for n in names if not table_paper.get(n) or any(map(math.isnan, table_paper[n].values()))
    ]
    if unreported:
        raise ValueError(
            f"claim {claim['id']} names {', '.join(unreported)}, which the paper does not "
            f"report: a claim compares the paper's rows (claims.yaml)"
        )
    return names


def _percent(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {m: 100 * v for m, v in values.items()}


def fmt(x: float | None, digits: int = 1) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:+.{digits}f}"
