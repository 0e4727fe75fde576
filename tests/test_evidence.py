"""Bootstrap intervals and the claims' verdicts, on predictions built so the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from trip_exp.report import evidence
from trip_exp.scoring.metrics import METRICS, Scores, average, frame_stats, operating_points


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
    for m in METRICS:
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
    } | extra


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
    assert [x.verdict for x in v] == ["supported", "contradicted", "inconclusive", "not run"]
    assert v[0].low > 0 and v[1].high < 0 and v[2].low == v[2].high == 0
    assert v[0].ours > 5  # F1 points between a good predictor and a weak one
    assert (v[0].seeds, v[0].holds, v[0].p_better) == (1, 1, 1.0)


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


def test_two_level_bootstrap_equals_a_direct_slow_computation(data):
    """Seeds drawn with replacement, then each drawn seed's run scored frame by frame on the
    same frames' draw, the max-F1 threshold chosen per drawn seed, averaged."""
    truth, probs = data
    seeds = [folds_of(truth, probs[s]) for s in (0.3, 0.4, 0.6)]
    w = evidence.draws(seeds[0], resamples=12, seed=5)
    fast = evidence.two_level_points(seeds, w, key=(7,))
    pick = evidence.seed_draws(3, 12, key=(7,))
    for b in range(12):
        values = []
        for s in pick[b]:
            skill = (0.3, 0.4, 0.6)[s]
            curves = []
            for name, frames in sorted(truth.items()):
                sc = Scores()
                for i, count in enumerate(w[name][b]):
                    for _ in range(count):
                        lab, m = frames[i]
                        sc.add(probs[skill][name][i], lab, m)
                curves.append(sc.curves())
            values.append(operating_points(average(curves))["max_f1"])
        for m in METRICS:
            slow = float(np.mean([v[m] for v in values]))
            assert fast[m][b] == pytest.approx(slow, abs=1e-12), (b, m)
    assert len({tuple(row) for row in pick}) > 1  # the seeds really are resampled


def test_a_claim_whose_seeds_disagree_is_not_supported():
    """The interval over seeds and frames lies above 0, but one seed on its own says the
    opposite: inconclusive, 2 of 3 seeds, P(A > B) below 1."""
    pt = {"a": {"f1": 40.0}, "b": {"f1": 35.0}}
    res = {
        "a": {"f1": np.full(100, 40.0) + np.linspace(0, 1, 100)},
        "b": {"f1": np.full(100, 35.0)},
    }
    per_seed = {
        "a": [{"f1": 44.0}, {"f1": 45.0}, {"f1": 31.0}],
        "b": [{"f1": 35.0}, {"f1": 35.0}, {"f1": 35.0}],
    }
    c = claim("a", ["b"])
    paper = {"a": {"f1": 50.0}, "b": {"f1": 45.0}}
    v = evidence.judge(c, paper, pt, res, per_seed)
    assert v.low > 0 and v.verdict == "inconclusive"
    assert (v.seeds, v.holds) == (3, 2) and v.p_better == pytest.approx(6 / 9)
    assert v.per_seed == [9.0, 10.0, -4.0]
    per_seed["a"][2] = {"f1": 39.0}
    assert evidence.judge(c, paper, pt, res, per_seed).verdict == "supported"


def test_one_seed_still_reports_and_says_seed_variance_is_not_measured(data):
    from trip_exp.report.text import claims_md

    truth, probs = data
    stats = {"I": {"good": [folds_of(truth, probs[0.6])], "weak": [folds_of(truth, probs[0.3])]}}
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in stats["I"]}}
    (v,) = evidence.evaluate_claims([claim("good", ["weak"])], paper, stats, resamples=200)
    text = claims_md([v])
    assert "one seed: seed variance not measured" in text
    assert "| 1 of 1 | 1.00 | **supported** |" in text


def test_approx_and_wins_claims(data):
    truth, probs = data
    stats = {"I": {"good": [folds_of(truth, probs[0.6])], "noise": [folds_of(truth, probs[0.3])]}}
    paper = {"I": {"good": {m: 55.0 for m in METRICS}, "noise": {m: 51.0 for m in METRICS}}}
    approx = claim("good", ["noise"], "approx", value=4.0, band=[0.0, 8.0])
    gain = evidence.evaluate_claims([approx], paper, stats)
    assert gain[0].paper == pytest.approx(4.0)
    assert gain[0].low > 8 and gain[0].verdict == "contradicted"  # far more than 4 points
    wins = evidence.evaluate_claims(
        [claim("good", ["noise"], "wins", count=4)], paper, stats, resamples=300
    )
    assert wins[0].paper == 5 and wins[0].verdict in ("supported", "inconclusive")
    assert wins[0].per_metric["f1"][1] > 0


@pytest.mark.parametrize(
    ("interval", "verdict"),
    [
        ((2.0, 7.0), "supported"),
        ((3.7, 11.3), "inconclusive"),
        ((8.5, 12.0), "contradicted"),
        ((-3.0, -0.5), "contradicted"),
        ((-1.0, 3.0), "inconclusive"),
    ],
)
def test_an_approx_claim_is_judged_against_its_band(interval, verdict):
    """Inside (0, 8]: supported; straddling an edge: inconclusive, even when the interval
    holds the paper's 4 points; wholly outside: contradicted."""
    low, high = interval
    res = {"a": {"f1": 30.0 + np.linspace(low, high, 1001)}, "b": {"f1": np.full(1001, 30.0)}}
    pt = {"a": {"f1": 30.0 + (low + high) / 2}, "b": {"f1": 30.0}}
    c = claim("a", ["b"], "approx", value=4.0, band=[0.0, 8.0])
    v = evidence.judge(c, {"a": {"f1": 34.0}, "b": {"f1": 30.0}}, pt, res)
    assert v.verdict == verdict, (v.low, v.high)


def test_claims_file_names_known_approaches():
    from trip_exp.report.tables import paper_rows

    keys = {r.key for r in paper_rows()}
    claims = evidence.load_claims()
    assert len(claims) >= 7
    for c in claims:
        for name in ([c["a"]] if isinstance(c["a"], str) else c["a"]) + list(c["b"]):
            assert name in keys, (c["id"], name)


def test_different_test_frames_are_not_paired(data):
    truth, probs = data
    a = folds_of(truth, probs[0.6])
    b = folds_of(
        {"f1": truth["f1"][:5], "f2": truth["f2"]},
        {"f1": probs[0.6]["f1"][:5], "f2": probs[0.6]["f2"]},
    )
    with pytest.raises(ValueError, match="different frames"):
        evidence.check_paired({"a": [a], "b": [b]})


def test_seeds_pool_into_the_interval(data):
    """Two seeds' runs: the seed mean's interval reaches both seeds' values (a resample may
    draw one seed twice) and is wider than either seed's frames-only interval."""
    truth, probs = data
    rng = np.random.default_rng(9)
    other = {k: predictions(rng, fr, 0.3) for k, fr in truth.items()}
    a, b = folds_of(truth, probs[0.6]), folds_of(truth, other)
    w = evidence.draws(a, resamples=400)
    alone = [evidence.intervals([x], w)["f1"] for x in (a, b)]
    both = evidence.intervals([a, b], w)["f1"]
    f1 = [100 * evidence.points(x, evidence.identity(x))["f1"][0] for x in (a, b)]
    assert both[0] <= min(f1) and both[1] >= max(f1)  # spans both seeds' values
    assert both[1] - both[0] > max(hi - lo for lo, hi in alone)  # wider than either alone


def test_another_row_leaves_every_other_rows_interval_alone(data):
    """Each approach draws its seeds from a stream named by its key, not by its place in the
    table: an exploratory run's row must not move the paper rows' intervals or verdicts."""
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
