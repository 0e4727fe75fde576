"""The paper's claims (`claims.yaml`) as verdicts with known error rates (docs/evidence.md,
"Verdicts"). A claim's contrast is paired by seed index: d_i = A's seed i - B's seed i (they
share the validation split and the frame order), its interval the t / Satterthwaite interval
of `intervals` over the d_i and the frames' draws (the same for every approach of a table).

- supported: the 95 % interval lies above 0 (false support <= 2.5 %); for "the best of
  several", above 0 against every competitor (an intersection-union test, no correction).
- contradicted: below 0 (<= 2.5 %); for best-of, below 0 against some competitor at the
  Bonferroni level 1 - 0.05 / k, so a false "contradicted" stays <= 2.5 %.
- equivalent (TOST): the 90 % interval inside (-margin, +margin), the one margin of
  claims.yaml (false equivalence <= 5 % when |true difference| >= margin); for best-of, the
  90 % interval against the strongest competitor B* inside and every other's lower bound
  above -margin.
- approx claims keep their band: supported when the 90 % interval lies inside it,
  contradicted when the 95 % interval lies wholly outside.
- inconclusive otherwise; withheld when a net of the claim did not learn.
Supported and contradicted take precedence over equivalent.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trip_exp.scoring.metrics import METRICS

from . import intervals
from .intervals import LEVEL, Estimate

CLAIMS_FILE = Path(__file__).with_name("claims.yaml")
KINDS = ("greater", "approx", "mean_greater", "wins")
MARGIN = 1.5  # claims.yaml's `margin`, fixed before any data (a test checks they agree)
EQUIVALENCE = 0.90  # TOST at 5 % a side: the 90 % interval


def load_claims(path: Path = CLAIMS_FILE) -> list[dict]:
    """The claims, each given the file's one equivalence `margin` (no claim may set its own)."""
    import yaml

    data = yaml.safe_load(Path(path).read_text())
    if "margin" not in data or not data.get("margin_reason"):
        raise ValueError(f"{path}: needs margin: and margin_reason: at the top")
    claims = data["claims"]
    for c in claims:
        if c["kind"] not in KINDS:
            raise ValueError(f"{path}: claim {c['id']} has unknown kind {c['kind']!r}")
        if c["kind"] == "approx" and len(c.get("band") or ()) != 2:
            raise ValueError(f"{path}: approx claim {c['id']} needs band: [low, high]")
        if "margin" in c:
            raise ValueError(f"{path}: claim {c['id']} sets a margin: one margin for all")
        c["margin"] = float(data["margin"])
    return claims


def as_list(x) -> list[str]:
    return [x] if isinstance(x, str) else list(x)


def band(claim: dict) -> tuple[float, float]:
    """An `approx` claim's allowed differences (low, high]: `band` in claims.yaml."""
    if "band" not in claim:
        raise ValueError(f"claim {claim['id']}: an approx claim needs band: [low, high]")
    low, high = (float(x) for x in claim["band"])
    return low, high


def claim_names(claim: dict, table_paper: dict[str, dict[str, float]]) -> list[str]:
    """A claim's approaches, its "best of" set `b` included: rows the paper reports (its
    numbers are in `table_paper`). An exploratory row (other settings, an approach the paper
    has not) has NaN there: the paper compared none, so none may stand in its set."""
    names = as_list(claim["a"]) + as_list(claim["b"])
    unreported = [
        n for n in names if not table_paper.get(n) or any(np.isnan(list(table_paper[n].values())))
    ]
    if unreported:
        raise ValueError(
            f"claim {claim['id']} names {', '.join(unreported)}, which the paper does not "
            f"report: a claim compares the paper's rows (claims.yaml)"
        )
    return names


def paper_difference(claim: dict, paper: dict, metric: str) -> float:
    """The paper's own difference: A - the best of B (mean of the pairs for mean_greater)."""
    a, b = as_list(claim["a"]), as_list(claim["b"])
    if claim["kind"] == "mean_greater":
        pairs = zip(a, b, strict=True)
        return float(np.mean([paper[x][metric] - paper[y][metric] for x, y in pairs]))
    return float(paper[a[0]][metric] - max(paper[y][metric] for y in b))


@dataclass
class Verdict:
    claim: dict
    paper: float
    ours: float | None = None  # our difference, A - B* (percentage points)
    low: float | None = None  # its 95 % interval
    high: float | None = None
    verdict: str = "not run"
    detail: str = ""
    per_metric: dict = field(default_factory=dict)  # wins: metric -> (difference, low, high)
    seeds: int = 0  # paired seeds (the fewest of the claim's approaches)
    per_seed: list = field(default_factory=list)  # d_i: the difference at seed i on its own
    holds: int = 0  # descriptive: seeds whose own d_i is above 0 (approx: in the band)
    p_better: float | None = None  # P(a run of A beats a run of B), all pairs, ties half
    p_better_low: float | None = None  # its approximate 95 % percentile interval
    p_better_high: float | None = None
    versus: str = ""  # B*: the competitor the difference is against
    low90: float | None = None  # the 90 % interval (equivalence, approx support)
    high90: float | None = None
    se: float | None = None
    df: float | None = None
    seed_var: float | None = None  # a
    frame_var: float | None = None  # b
    n_seeds: int = 0
    n_units: int = 0
    n_folds: int = 0
    mdd: float | None = None  # minimum detectable difference at 80 % power (None: n/a)
    mc_error: float | None = None  # Monte Carlo error of the 95 % ends (largest of the claim's)
    paper_excluded: bool | None = None  # the paper's difference lies outside our 95 % interval
    per_competitor: dict = field(default_factory=dict)  # name -> its contrast (`competitor`)
    margin: float | None = None
    resamples: int = 0  # the frames' resamples the interval's frame variance came from


def mdd_at(v: Verdict, seeds: int, frame_factor: float = 1.0) -> float:
    """The MDD the claim would have with `seeds` seeds and `frame_factor` times the test
    frames: a scaled by n / seeds, b by 1 / frame_factor, df recomputed (df_f scaled too)."""
    if v.se is None:
        raise ValueError(f"claim {v.claim['id']}: no interval, so no power ({v.verdict})")
    e = Estimate(v.ours, v.seed_var, v.frame_var, v.n_seeds, v.n_units, v.n_folds)
    return e.scaled(seeds, frame_factor).mdd()


def competitor(e: Estimate, k: int) -> dict:
    """One contrast's numbers: its 95 %, 90 % and Bonferroni (1 - 0.05 / k) intervals."""
    (lo, hi), (lo90, hi90) = e.interval(), e.interval(EQUIVALENCE)
    lo_k, hi_k = e.interval(1 - (1 - LEVEL) / k)
    return {
        "ours": e.value, "low": lo, "high": hi, "low90": lo90, "high90": hi90,
        "low_adjusted": lo_k, "high_adjusted": hi_k, "se": e.se, "df": e.df, "mdd": e.mdd(),
    }  # fmt: skip


def difference_verdict(ests: dict[str, Estimate], best: str, margin: float) -> str:
    """greater / mean_greater: supported, contradicted, equivalent, inconclusive (module doc)."""
    k = len(ests)
    if all(e.interval()[0] > 0 for e in ests.values()):
        return "supported"
    if any(e.interval(1 - (1 - LEVEL) / k)[1] < 0 for e in ests.values()):
        return "contradicted"
    lo, hi = ests[best].interval(EQUIVALENCE)
    if (
        -margin < lo
        and hi < margin
        and all(e.interval(EQUIVALENCE)[0] > -margin for e in ests.values())
    ):
        return "equivalent"
    return "inconclusive"


def approx_verdict(e: Estimate, allowed: tuple[float, float]) -> str:
    """approx: supported when the 90 % interval lies in the band (low, high], contradicted
    when the 95 % interval lies wholly outside it."""
    low, high = allowed
    (lo90, hi90), (lo, hi) = e.interval(EQUIVALENCE), e.interval()
    if low < lo90 and hi90 <= high:
        return "supported"
    if hi <= low or lo > high:
        return "contradicted"
    return "inconclusive"


def seed_values(tv, name: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """An approach's per-seed points (n,) and per-seed resampled values (n x R)."""
    return (
        np.array([p[metric] for p in tv.per_seed[name]]),
        np.asarray(tv.seed_resampled[name][metric]),
    )


def sides(claim: dict, tv, metric: str, versus: list[str]) -> tuple:
    """(A per seed, A resampled, B per seed, B resampled), paired by index, n the fewest
    seeds: A - B is the contrast (mean_greater: the pairs' means on each side)."""
    a = as_list(claim["a"]) if claim["kind"] == "mean_greater" else as_list(claim["a"])[:1]
    n = min(len(tv.per_seed[x]) for x in a + versus)
    av = [seed_values(tv, x, metric) for x in a]
    bv = [seed_values(tv, y, metric) for y in versus]
    return (
        np.mean([p[:n] for p, _ in av], axis=0),
        np.mean([r[:n] for _, r in av], axis=0),
        np.mean([p[:n] for p, _ in bv], axis=0),
        np.mean([r[:n] for _, r in bv], axis=0),
    )


def contrast(claim: dict, tv, metric: str, versus: list[str]) -> tuple[Estimate, np.ndarray]:
    a, a_res, b, b_res = sides(claim, tv, metric, versus)
    e = intervals.estimate(a - b, (a_res - b_res).mean(axis=0), tv.n_units, tv.n_folds)
    return e, a - b


def judge(claim: dict, paper: dict, tv, not_learned=(), seed: int = 0) -> Verdict:
    """`paper`: approach -> metric -> percent; `tv`: the table's `evidence.TableValues`, None
    when an approach of the claim has no run. `not_learned`: the claim's approaches that did
    not learn, whose claim gets no verdict."""
    v = (_judge_wins if claim["kind"] == "wins" else _judge_difference)(claim, paper, tv, seed)
    v.resamples = 0 if tv is None else tv.resamples
    if tv is not None and not_learned:
        v.verdict = "withheld"
        v.detail = "the nets did not learn: " + ", ".join(not_learned)
    return v


def _judge_difference(claim: dict, paper: dict, tv, seed: int) -> Verdict:
    metric, kind = claim["metric"], claim["kind"]
    v = Verdict(claim, paper_difference(claim, paper, metric))
    if tv is None:
        return v
    b = as_list(claim["b"])
    if kind == "mean_greater":
        ests = {"mean of the pairs": contrast(claim, tv, metric, b)}
        best, groups = "mean of the pairs", {"mean of the pairs": b}
    else:
        groups = {y: [y] for y in b}
        ests = {y: contrast(claim, tv, metric, [y]) for y in b}
        best = max(b, key=lambda y: tv.point[y][metric])  # B*, chosen once on the points
    e, d = ests[best]
    _fill(v, e, d, {y: competitor(x, len(ests)) for y, (x, _) in ests.items()})
    v.versus = best
    v.mc_error = max(x.mc_error for x, _ in ests.values())
    if kind == "approx":
        low, high = band(claim)
        v.holds = int(((d > low) & (d <= high)).sum())
        v.verdict = approx_verdict(e, (low, high))
    else:
        v.margin = float(claim.get("margin", MARGIN))
        v.verdict = difference_verdict({y: x for y, (x, _) in ests.items()}, best, v.margin)
    a, a_res, bb, b_res = sides(claim, tv, metric, groups[best])
    v.p_better = float(intervals.pairs_better(a, bb))
    rng = np.random.default_rng([seed, intervals.stream_of(claim["id"])])
    v.p_better_low, v.p_better_high = intervals.p_better_interval(a_res, b_res, rng)
    return v


def _fill(v: Verdict, e: Estimate, d: np.ndarray, per_competitor: dict) -> None:
    """The reported contrast's numbers onto the verdict."""
    v.ours, (v.low, v.high) = e.value, e.interval()
    v.low90, v.high90 = e.interval(EQUIVALENCE)
    v.se, v.df, v.seed_var, v.frame_var = e.se, e.df, e.seed_var, e.frame_var
    v.n_seeds = v.seeds = e.n_seeds
    v.n_units, v.n_folds, v.mdd = e.n_units, e.n_folds, e.mdd()
    v.per_seed = [float(x) for x in d]
    v.holds = int((d > 0).sum())
    v.paper_excluded = bool(v.paper < v.low or v.paper > v.high)
    v.per_competitor = per_competitor


def _judge_wins(claim: dict, paper: dict, tv, seed: int) -> Verdict:
    """wins: A beats B on at least `count` metrics. A metric is a clear win when its paired
    95 % interval lies above 0, a clear loss below; no interval on the count, no power."""
    a, b = as_list(claim["a"])[0], as_list(claim["b"])[0]
    need = int(claim["count"])
    v = Verdict(claim, float(sum(paper[a][m] > paper[b][m] for m in METRICS)))
    if tv is None:
        return v
    wins = losses = 0
    won = 0
    for m in METRICS:
        e, d = contrast(claim, tv, m, [b])
        lo, hi = e.interval()
        v.per_metric[m] = (e.value, lo, hi)
        wins, losses = wins + (lo > 0), losses + (hi < 0)
        won = won + (d > 0)
        v.mc_error = max(v.mc_error or 0.0, e.mc_error)
        v.n_seeds = v.seeds = e.n_seeds
        v.n_units, v.n_folds = e.n_units, e.n_folds
    v.versus = b
    v.ours = float(sum(tv.point[a][m] > tv.point[b][m] for m in METRICS))
    v.holds = int((np.asarray(won) >= need).sum())  # seeds that win `count` metrics alone
    v.detail = f"clear wins {wins}, clear losses {losses} of {len(METRICS)}"
    v.verdict = (
        "supported" if wins >= need else "contradicted" if len(METRICS) - losses < need
        else "inconclusive"
    )  # fmt: skip
    return v
