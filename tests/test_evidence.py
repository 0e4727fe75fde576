"""Intervals and the claims' verdicts, on predictions built so the answer is known: the t /
Satterthwaite interval against a direct computation, each verdict and its precedence, the
per-competitor rule of "best of", the paper-excluded flag, the MDD and its prediction for
other designs, P(a run of A beats a run of B), resampling units, and the Monte Carlo error at
the report's resamples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special
from scipy import stats as st

from trip_exp.report import evidence, intervals, verdicts
from trip_exp.report.intervals import Estimate
from trip_exp.scoring.metrics import (
    METRICS,
    THRESHOLDS,
    Scores,
    average,
    frame_stats,
    operating_points,
)


def frames_of(rng, n, size=(12, 16)):
    """Labels with one object each, as (labels, masks)."""
    out = []
    for _ in range(n):
        labels = np.zeros(size, np.uint8)
        y, x = rng.integers(0, size[0] - 4), rng.integers(0, size[1] - 5)
        labels[y : y + 3, x : x + 4] = 1
        out.append((labels, labels[None].astype(bool)))
    return out


def predictions(rng, frames, skill: float):
    """Trip probabilities that separate the classes by `skill` (0: noise)."""
    return [
        np.clip(rng.random(lab.shape) * (1 - skill) + skill * lab, 0, 1).astype(np.float32)
        for lab, _ in frames
    ]


def folds_of(truth, probs) -> evidence.Folds:
    folds = {}
    for name, frames in truth.items():
        singles = [Scores().add(p, lab, m) for p, (lab, m) in zip(probs[name], frames, strict=True)]
        folds[name] = frame_stats(singles) | {
            "frames": np.array([f"{name}/{i}" for i in range(len(frames))])
        }
    return evidence.Folds(folds)


SKILLS = (0.0, 0.3, 0.35, 0.4, 0.6)


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    truth = {"f1": frames_of(rng, 6), "f2": frames_of(rng, 5)}
    probs = {s: {k: predictions(rng, fr, s) for k, fr in truth.items()} for s in SKILLS}
    return truth, probs


def claim(a, b, kind="greater", **extra):
    return {
        "id": "t",
        "section": "V",
        "words": "w",
        "kind": kind,
        "table": "I",
        "metric": "f1",
        "a": a,
        "b": b,
        "margin": evidence.MARGIN,
    } | extra


def est(low: float, high: float) -> Estimate:
    """An estimate whose 95 % interval is (low, high): frames only, df near infinite."""
    half = (high - low) / 2
    return Estimate((low + high) / 2, 0.0, (half / st.norm.ppf(0.975)) ** 2, 1, 10**9, 1)


# --- binned frames: fold runs of realistic size, straight as histograms -----------------------

EDGES = special.logit(np.clip(THRESHOLDS[1:], 0, 1 - 1e-12))  # a score's bin edges, logit scale


def binned_fold(rng, name: str, difficulty: np.ndarray, skill: float) -> dict:
    """A fold's frame_stats: each frame's pixels binned from logit-normal scores (trip pixels
    centred on `skill` + the frame's difficulty), 3 objects of 40 pixels a frame."""
    n, bins = len(difficulty), len(THRESHOLDS)
    pixels, objects = np.zeros((n, bins, 2), np.int32), np.zeros((n, bins), np.int32)
    other = np.diff(np.r_[0.0, st.norm.cdf(EDGES + 2.5), 1.0])
    for f in range(n):
        trip = np.diff(np.r_[0.0, st.norm.cdf(EDGES - skill - difficulty[f]), 1.0])
        pixels[f, :, 0] = rng.multinomial(20000, other)
        pixels[f, :, 1] = rng.multinomial(int(800 * np.exp(rng.normal(0, 0.5))), trip)
        for u in rng.random(3) ** (1 / 40):  # an object's highest probability: max of 40
            objects[f, min(np.searchsorted(np.cumsum(trip), u), bins - 1)] += 1
    frames = np.array([f"{name}/{i}" for i in range(n)])
    return {"pixels": pixels, "objects": objects, "n_objects": np.full(n, 3), "frames": frames}


def binned_table(rng, skills: dict[str, float], seeds=3, frames=(30, 30), seed_sd=0.05):
    difficulty = {f"fold{i}": rng.normal(0, 0.6, n) for i, n in enumerate(frames)}
    return {
        k: [
            evidence.Folds(
                {
                    f: binned_fold(rng, f, d, s + rng.normal(0, seed_sd))
                    for f, d in difficulty.items()
                }
            )
            for _ in range(seeds)
        ]
        for k, s in skills.items()
    }


def synthetic(per_seed: dict[str, list[float]], frame_sd: float = 1.0, resamples: int = 4000):
    """TableValues with given per-seed F1s (every metric the same) and a frame component of
    sd `frame_sd` per approach (independent across approaches, shared by its seeds)."""
    rng = np.random.default_rng(1)
    points = {k: [dict.fromkeys(METRICS, x) for x in v] for k, v in per_seed.items()}
    res = {}
    for k, v in per_seed.items():
        noise = frame_sd * rng.standard_normal(resamples)
        res[k] = {m: np.asarray(v)[:, None] + noise for m in METRICS}
    return evidence.make_values(points, res, n_units=100, n_folds=4)


PAPER = {k: dict.fromkeys(METRICS, 50.0) for k in ("a", "b", "c", "d")}


# --- the statistic --------------------------------------------------------------------------


def test_point_estimate_is_the_tables_number(data):
    truth, probs = data
    folds = folds_of(truth, probs[0.6])
    point = evidence.points(folds, evidence.identity(folds))
    curves = []
    for name, frames in truth.items():
        s = Scores()
        for p, (lab, m) in zip(probs[0.6][name], frames, strict=True):
            s.add(p, lab, m)
        curves.append(s.curves())
    expected = operating_points(average(curves))["max_f1"]
    for m in [*METRICS, "threshold"]:
        assert point[m][0] == pytest.approx(expected[m], abs=1e-12), m


def test_intervals_equal_a_direct_slow_resampling(data):
    truth, probs = data
    folds = folds_of(truth, probs[0.6])
    w = evidence.draws(folds, resamples=25, seed=3)
    fast = evidence.points(folds, w)
    for b in range(25):
        curves = []
        for name, frames in sorted(truth.items()):
            s = Scores()
            for i, count in enumerate(w[name][b]):
                for _ in range(count):  # the resample, frame by frame
                    lab, m = frames[i]
                    s.add(probs[0.6][name][i], lab, m)
            curves.append(s.curves())
        slow = operating_points(average(curves))["max_f1"]
        for m in METRICS:
            assert fast[m][b] == pytest.approx(slow[m], abs=1e-12), (b, m)


def test_the_t_interval_equals_a_direct_computation(data):
    """estimate = the seed mean of the per-seed points; a = s^2 / n; b = the variance over
    frame resamples of the seed mean with the seeds fixed (each seed's run scored on the same
    resampled frames), times U/(U - folds); df Satterthwaite's; interval = estimate +-
    t(0.975, df) sqrt(a + b)."""
    truth, probs = data
    seeds = [folds_of(truth, probs[s]) for s in (0.3, 0.35, 0.4)]
    tv = evidence.table_values({"x": seeds}, resamples=60, seed=5)
    w = evidence.draws(seeds[0], resamples=60, seed=5)
    one = evidence.identity(seeds[0])
    per_seed = np.array([100 * evidence.points(s, one)["f1"][0] for s in seeds])
    seed_mean = np.mean([100 * evidence.points(s, w)["f1"] for s in seeds], axis=0)
    # b with the bootstrap's (n - 1)/n undone, pooled over the folds: 11 units in 2 folds
    a, b = per_seed.var(ddof=1) / 3, seed_mean.var(ddof=1) * 11 / (11 - 2)
    df_f = 11 - 2  # 11 frames, 2 folds
    df = (a + b) ** 2 / (a**2 / 2 + b**2 / df_f)
    half = st.t.ppf(0.975, df) * math.sqrt(a + b)
    e = tv.ci["x"]["f1"]
    assert (e.seed_var, e.frame_var, e.df, e.n_units, e.n_folds) == pytest.approx((a, b, df, 11, 2))
    assert e.interval() == pytest.approx((per_seed.mean() - half, per_seed.mean() + half))
    assert tv.point["x"]["f1"] == pytest.approx(per_seed.mean())


def test_one_seed_has_frames_only_and_its_df(data):
    truth, probs = data
    tv = evidence.table_values({"x": [folds_of(truth, probs[0.4])]}, resamples=100)
    e = tv.ci["x"]["f1"]
    assert e.seed_var == 0 and e.n_seeds == 1 and e.df == pytest.approx(11 - 2)


def test_seeds_widen_the_interval(data):
    """Two seeds' runs: the seed mean's interval is wider than either seed's frames-only one,
    and its seed component is the two values' variance over 2."""
    truth, probs = data
    rng = np.random.default_rng(9)
    other = {k: predictions(rng, fr, 0.3) for k, fr in truth.items()}
    a, b = folds_of(truth, probs[0.6]), folds_of(truth, other)
    w = evidence.draws(a, resamples=400)
    alone = [evidence.cell_intervals([x], w)["f1"] for x in (a, b)]
    both = evidence.cell_intervals([a, b], w)["f1"]
    assert both[1] - both[0] > max(hi - lo for lo, hi in alone)
    tv = evidence.table_values({"x": [a, b]}, resamples=400)
    f1 = [p["f1"] for p in tv.per_seed["x"]]
    assert tv.ci["x"]["f1"].seed_var == pytest.approx(np.var(f1, ddof=1) / 2)


def test_resampling_units_are_blocks_within_a_sequence():
    names = ["s1/0", "s1/1", "s1/2", "s2/0", "s2/1", "s2/2", "s2/3"]
    assert intervals.units(names).tolist() == list(range(7))
    assert intervals.units(names, 2).tolist() == [0, 0, 1, 2, 2, 3, 3]
    assert intervals.units(names, 3).tolist() == [0, 0, 0, 1, 1, 1, 2]
    with pytest.raises(ValueError):
        intervals.units(names, 0)


def test_a_cluster_is_drawn_whole(data):
    truth, probs = data
    folds = folds_of(truth, probs[0.4])
    w = evidence.draws(folds, resamples=50, seed=1, cluster=2)
    assert folds.n_units(2) == 3 + 3  # folds of 6 and 5 frames, blocks of 2
    assert np.array_equal(w["f1"][:, 0], w["f1"][:, 1])  # a block's frames go together
    assert np.array_equal(w["f2"][:, 2], w["f2"][:, 3])
    assert (w["f1"].sum(axis=1) == 6).all()  # 3 blocks of 2 drawn
    tv = evidence.table_values({"x": [folds]}, resamples=50, cluster=2)
    assert tv.ci["x"]["f1"].frame_df == 6 - 2


# --- the verdicts ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("interval", "verdict"),
    [
        ((0.5, 4.0), "supported"),
        ((-4.0, -0.5), "contradicted"),
        ((-0.8, 0.9), "equivalent"),
        ((-0.5, 3.0), "inconclusive"),
        ((0.2, 1.0), "supported"),  # also inside the margin: supported takes precedence
        ((-1.0, -0.1), "contradicted"),  # ... and contradicted
        ((-2.0, 1.0), "inconclusive"),  # its 90 % interval (-1.76, 0.76) reaches past -1.5
    ],
)
def test_each_verdict_and_its_precedence(interval, verdict):
    assert verdicts.difference_verdict({"b": est(*interval)}, "b", evidence.MARGIN) == verdict


def test_equivalence_is_the_90_percent_interval_inside_the_margin():
    """95 % (-1.7, 1.7) reaches past 1.5, its 90 % interval (-1.43, 1.43) does not."""
    e = est(-1.7, 1.7)
    assert e.interval(0.90)[1] < 1.5 < e.interval()[1]
    assert verdicts.difference_verdict({"b": e}, "b", 1.5) == "equivalent"


def test_best_of_is_judged_against_each_competitor():
    """A beats B clearly and ties C: not supported (C's interval holds 0), the difference shown
    is against C (the higher point), and both competitors' intervals are kept."""
    tv = synthetic({"a": [40, 41, 40.5], "b": [30, 30.5, 31], "c": [40.2, 41.3, 40.4]}, 0.3)
    v = verdicts.judge(claim("a", ["b", "c"]), PAPER, tv)
    assert v.versus == "c" and v.ours == pytest.approx(40.5 - 40.6333, abs=1e-3)
    assert set(v.per_competitor) == {"b", "c"}
    assert v.per_competitor["b"]["low"] > 5 and v.per_competitor["c"]["low"] < 0
    assert (v.low, v.high) == (v.per_competitor["c"]["low"], v.per_competitor["c"]["high"])
    assert v.verdict in ("inconclusive", "equivalent")
    # Without the tie, every competitor's interval is above 0: supported.
    tv = synthetic({"a": [40, 41, 40.5], "b": [30, 30.5, 31], "c": [35, 35.2, 34.9]}, 0.3)
    assert verdicts.judge(claim("a", ["b", "c"]), PAPER, tv).verdict == "supported"


def test_best_of_contradiction_needs_the_bonferroni_level():
    """Against 3 competitors a false "contradicted" is kept at 2.5 % by the 1 - 0.05/3 level:
    an interval below 0 at 95 % but not at 98.3 % does not contradict."""
    ests = {"b": est(-3.0, -0.2), "c": est(1.0, 5.0), "d": est(2.0, 6.0)}
    assert ests["b"].interval(1 - 0.05 / 3)[1] > 0
    assert verdicts.difference_verdict(ests, "b", 1.5) == "inconclusive"
    ests["b"] = est(-5.0, -1.5)
    assert verdicts.difference_verdict(ests, "b", 1.5) == "contradicted"


def test_best_of_equivalence_needs_every_competitor_above_minus_the_margin():
    ests = {"b": est(-1.0, 1.0), "c": est(-1.8, 3.0)}  # c's 90 % lower bound about -1.4
    assert verdicts.difference_verdict(ests, "b", 1.5) == "equivalent"
    ests["c"] = est(-2.5, 3.0)
    assert verdicts.difference_verdict(ests, "b", 1.5) == "inconclusive"


def test_no_every_seed_gate():
    """One seed of ten on its own says the opposite; the interval over the seeds and frames
    lies above 0: supported (the count of seeds is descriptive)."""
    a = [45.0, 44.0, 46.0, 45.5, 44.5, 45.0, 46.0, 44.0, 45.0, 38.0]
    tv = synthetic({"a": a, "b": [40.0] * 10}, 0.3)
    v = verdicts.judge(claim("a", ["b"]), PAPER, tv)
    assert v.low > 0 and v.verdict == "supported"
    assert (v.seeds, v.holds) == (10, 9) and v.per_seed[-1] == pytest.approx(-2.0)


def test_seeds_are_paired_by_index():
    """A's seed i against B's seed i: B's runs rotated by one seed change d_i and the seed
    variance, not the mean."""
    tv = synthetic({"a": [40.0, 44.0, 48.0], "b": [39.0, 43.0, 47.0], "c": [47.0, 39.0, 43.0]})
    paired = verdicts.judge(claim("a", ["b"]), PAPER, tv)
    rotated = verdicts.judge(claim("a", ["c"]), PAPER, tv)
    assert paired.per_seed == pytest.approx([1.0, 1.0, 1.0]) and paired.seed_var == 0
    assert rotated.ours == pytest.approx(paired.ours) and rotated.seed_var > 5


@pytest.mark.parametrize(
    ("interval", "verdict"),
    [
        ((2.0, 7.0), "supported"),
        ((-0.2, 7.0), "supported"),  # the 90 % interval (0.38, 6.42) lies inside (0, 8]
        ((3.7, 11.3), "inconclusive"),
        ((8.5, 12.0), "contradicted"),
        ((-3.0, -0.5), "contradicted"),
        ((-1.0, 3.0), "inconclusive"),
    ],
)
def test_an_approx_claim_is_judged_against_its_band(interval, verdict):
    """Supported: the 90 % interval inside the band (0, 8] (an equivalence test, even when the
    interval holds the paper's 4 points it must also fit the band); contradicted: the 95 %
    interval wholly outside."""
    assert verdicts.approx_verdict(est(*interval), (0.0, 8.0)) == verdict


def test_verdicts_on_a_clear_win_a_clear_loss_and_a_tie(data):
    truth, probs = data
    stats = {
        "I": {
            "good": [folds_of(truth, probs[0.6])],
            "weak": [folds_of(truth, probs[0.3])],
            "same": [folds_of(truth, probs[0.6])],
        }
    }
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in ("good", "weak", "same")}}
    claims = [
        claim("good", ["weak"]),
        claim("weak", ["good"]),
        claim("good", ["same"]),
        claim("good", ["missing"]),
    ]
    paper["I"]["missing"] = {m: 1.0 for m in METRICS}
    v = evidence.evaluate_claims(claims, paper, stats, resamples=300)
    assert [x.verdict for x in v] == ["supported", "contradicted", "equivalent", "not run"]
    assert v[0].low > 0 and v[1].high < 0 and v[2].low == v[2].high == 0
    assert v[0].ours > 5  # F1 points between a good predictor and a weak one
    assert (v[0].seeds, v[0].holds, v[0].p_better) == (1, 1, 1.0)
    assert v[0].seed_var == 0 and v[0].df == pytest.approx(9) and v[0].n_units == 11


def test_the_paper_excluded_flag():
    tv = synthetic({"a": [40.0, 41.0, 40.5], "b": [38.0, 38.5, 38.2]}, 0.3)
    far = {"a": dict.fromkeys(METRICS, 55.0), "b": dict.fromkeys(METRICS, 45.0)}
    near = {"a": dict.fromkeys(METRICS, 52.3), "b": dict.fromkeys(METRICS, 50.0)}
    v_far, v_near = (verdicts.judge(claim("a", ["b"]), p, tv) for p in (far, near))
    assert v_far.paper == 10.0 and v_far.high < 10 and v_far.paper_excluded is True
    assert v_near.low < 2.3 < v_near.high and v_near.paper_excluded is False


def test_the_mdd_and_its_prediction_for_other_designs():
    tv = synthetic({"a": [40.0, 43.0, 41.0], "b": [39.0, 40.0, 41.5]}, 0.8)
    v = verdicts.judge(claim("a", ["b"]), PAPER, tv)
    assert v.mdd == pytest.approx((st.t.ppf(0.975, v.df) + st.t.ppf(0.8, v.df)) * v.se)
    assert verdicts.mdd_at(v, 3, 1) == pytest.approx(v.mdd)
    assert verdicts.mdd_at(v, 10, 1) < v.mdd and verdicts.mdd_at(v, 3, 4) < v.mdd
    assert verdicts.mdd_at(v, 30, 4) < verdicts.mdd_at(v, 10, 4) < verdicts.mdd_at(v, 10, 1)
    e = Estimate(v.ours, v.seed_var, v.frame_var, 3, 100, 4).scaled(10, 2)
    assert (e.seed_var, e.frame_var, e.n_units) == pytest.approx(
        (v.seed_var * 3 / 10, v.frame_var / 2, 200)
    )
    assert evidence.mdd_at is verdicts.mdd_at


def test_p_better_is_labelled_and_bounded():
    from trip_exp.report.text import claims_md

    tv = synthetic({"a": [40.0, 43.0, 41.0], "b": [39.0, 44.0, 40.0]}, 0.8)
    v = verdicts.judge(claim("a", ["b"]), PAPER, tv)
    assert v.p_better == pytest.approx(5.5 / 9)  # 40 > 39 and ties 40; 43, 41 > 39, 40
    assert 0 <= v.p_better_low <= v.p_better_high <= 1
    assert "P(a run of A beats a run of B) [approx. 95 %]" in claims_md([v])
    ties = intervals.pairs_better(np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    assert ties == pytest.approx(0.5)


def test_one_seed_still_reports_and_says_seed_variance_is_not_measured(data):
    from trip_exp.report.text import claims_md

    truth, probs = data
    stats = {"I": {"good": [folds_of(truth, probs[0.6])], "weak": [folds_of(truth, probs[0.3])]}}
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in stats["I"]}}
    (v,) = evidence.evaluate_claims([claim("good", ["weak"])], paper, stats, resamples=200)
    text = claims_md([v])
    assert "one seed: seed variance not measured" in text
    assert "| 1 of 1 | 1.00 [1.00, 1.00] | **supported** |" in text


def test_approx_and_wins_claims(data):
    from trip_exp.report.text import claims_csv, claims_md

    truth, probs = data
    stats = {"I": {"good": [folds_of(truth, probs[0.6])], "noise": [folds_of(truth, probs[0.3])]}}
    paper = {"I": {"good": {m: 55.0 for m in METRICS}, "noise": {m: 51.0 for m in METRICS}}}
    approx = claim("good", ["noise"], "approx", value=4.0, band=[0.0, 8.0])
    gain = evidence.evaluate_claims([approx], paper, stats, resamples=300)
    assert gain[0].paper == pytest.approx(4.0)
    assert gain[0].low > 8 and gain[0].verdict == "contradicted"  # far more than 4 points
    wins = evidence.evaluate_claims(
        [claim("good", ["noise"], "wins", count=4)], paper, stats, resamples=300
    )
    w = wins[0]
    assert w.paper == 5 and w.verdict in ("supported", "inconclusive")
    assert w.per_metric["f1"][1] > 0 and w.detail.startswith("clear wins ")
    assert w.low is w.high is w.mdd is w.p_better is None  # no interval, no power
    assert "| n/a | n/a |" in claims_md(wins) and w.detail in claims_md(wins)
    with pytest.raises(ValueError, match="no power"):
        verdicts.mdd_at(w, 10)
    row = dict(zip(*(x.split(",") for x in claims_csv(wins).splitlines()), strict=True))
    assert (row["ours"], row["ci_low"], row["ci_high"], row["mdd"]) == ("3.00", "", "", "")


def test_a_claim_between_approaches_at_the_trivial_level_is_withheld(data):
    """Noise scores at least the trivial F1 (its max-F1 threshold may be 0), and a little
    more by chance: no verdict on nets that learned nothing, whichever way they differ."""
    truth, probs = data
    rng = np.random.default_rng(4)
    other = {k: predictions(rng, fr, 0.0) for k, fr in truth.items()}
    stats = {"I": {"noise": [folds_of(truth, probs[0.0])], "other": [folds_of(truth, other)]}}
    stats["I"]["good"] = [folds_of(truth, probs[0.6])]
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in stats["I"]}}
    tv = evidence.table_values(stats["I"], resamples=300)
    assert tv.learned == {"noise": False, "other": False, "good": True}
    v = evidence.evaluate_claims(
        [claim("noise", ["other"]), claim("good", ["noise"])], paper, stats, resamples=300
    )
    assert [x.verdict for x in v] == ["withheld", "withheld"]
    assert v[1].detail == "the nets did not learn: noise" and v[1].low > 0


# --- the claims file, pairing, rows ---------------------------------------------------------


def test_claims_file_names_known_approaches_and_one_margin(tmp_path):
    import yaml

    from trip_exp.report.tables import paper_rows

    keys = {r.key for r in paper_rows()}
    claims = evidence.load_claims()
    assert len(claims) >= 7
    for c in claims:
        for name in ([c["a"]] if isinstance(c["a"], str) else c["a"]) + list(c["b"]):
            assert name in keys, (c["id"], name)
        assert c["margin"] == evidence.MARGIN == 1.5
    data = yaml.safe_load(verdicts.CLAIMS_FILE.read_text())
    assert data["margin"] == evidence.MARGIN and "smallest" in data["margin_reason"]
    data["claims"][0]["margin"] = 0.5
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="one margin for all"):
        evidence.load_claims(tmp_path / "c.yaml")


def test_different_test_frames_are_not_paired(data):
    truth, probs = data
    a = folds_of(truth, probs[0.6])
    b = folds_of(
        {"f1": truth["f1"][:5], "f2": truth["f2"]},
        {"f1": probs[0.6]["f1"][:5], "f2": probs[0.6]["f2"]},
    )
    with pytest.raises(ValueError, match="different frames"):
        evidence.check_paired({"a": [a], "b": [b]})


def test_another_row_leaves_every_other_rows_interval_alone(data):
    """The frames' draws are the table's, not a row's: an exploratory run's row must not move
    the paper rows' intervals or verdicts."""
    truth, probs = data
    rng = np.random.default_rng(4)
    seeds = {
        key: [
            folds_of(truth, {k: predictions(rng, fr, skill) for k, fr in truth.items()})
            for _ in range(3)
        ]
        for key, skill in (("none-hha", 0.6), ("none-rgb", 0.35))
    }
    extra = [folds_of(truth, probs[0.4])] * 3
    alone = evidence.table_values(seeds, resamples=50)
    more = evidence.table_values(seeds | {"late_overlay-hha.combine_max": extra}, resamples=50)
    for key in seeds:
        for m in METRICS:
            assert np.array_equal(alone.resampled[key][m], more.resampled[key][m]), (key, m)
            assert alone.ci[key][m] == more.ci[key][m]


def test_an_exploratory_row_never_enters_a_claims_best_of_set(data):
    """A variant row (NaN paper values: the paper has it not) with the best F1 of all leaves
    a "best of" claim as it was, and a claim that names it is refused."""
    truth, probs = data
    stats = {"I": {k: [folds_of(truth, probs[s])] for k, s in (("a", 0.6), ("b", 0.3))}}
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in ("a", "b")}}
    best = claim("a", ["b"])
    (alone,) = evidence.evaluate_claims([best], paper, stats, resamples=200)
    stats["I"]["b.combine_max"] = [folds_of(truth, probs[0.6])]
    paper["I"]["b.combine_max"] = {m: float("nan") for m in METRICS}
    (again,) = evidence.evaluate_claims([best], paper, stats, resamples=200)
    assert (again.verdict, again.ours, again.low) == (alone.verdict, alone.ours, alone.low)
    assert alone.verdict == "supported"
    with pytest.raises(ValueError, match="b.combine_max, which the paper does not report"):
        evidence.evaluate_claims([claim("a", ["b", "b.combine_max"])], paper, stats)


# --- Monte Carlo error ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def binned():
    rng = np.random.default_rng(3)
    return binned_table(rng, {"a": -0.2, "b": -0.3})


def test_the_monte_carlo_error_at_the_reports_resamples(binned):
    """At `RESAMPLES` every cell's and claim's interval ends move by at most 0.05 point from
    one set of draws to another (estimated from 20 batches), on a table of Table I's frames
    per fold and interval widths."""
    tv = evidence.table_values(binned, evidence.RESAMPLES)
    f1 = tv.ci["a"]["f1"]
    assert 2.0 < f1.half() < 8.0, f1  # a realistic width: the error scales with it
    assert tv.resamples == evidence.RESAMPLES and tv.mc_error <= 0.05
    paper = {"I": {k: dict.fromkeys(METRICS, 50.0) for k in binned}}
    (v,) = evidence.evaluate_claims([claim("a", ["b"])], paper, {}, values={"I": tv})
    assert v.mc_error <= 0.05 and v.resamples == evidence.RESAMPLES


def test_the_monte_carlo_error_estimate_is_the_ends_spread_over_draws(binned):
    """The batches' estimate agrees (within a factor of 2) with the sd of the end over
    independent sets of draws."""
    one = {"a": binned["a"]}
    ends = [evidence.table_values(one, 1000, seed=s).ci["a"]["f1"] for s in range(12)]
    spread = np.std([e.interval()[1] for e in ends], ddof=1)
    estimated = np.mean([e.mc_error for e in ends])
    assert 0.5 < estimated / spread < 2.0, (estimated, spread)


def test_more_resamples_until_the_target(binned):
    one = {"a": binned["a"][:1]}
    tv = evidence.table_values(one, 200, mc_target=0.0, max_resamples=600)
    assert tv.resamples == 600  # the target cannot be met: it stops at the cap
    tv = evidence.table_values(one, 200, mc_target=10.0)
    assert tv.resamples == 200
