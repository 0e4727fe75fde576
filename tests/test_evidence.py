"""Bootstrap intervals and the claims' verdicts, on predictions built so the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from trip_exp import evidence
from trip_exp.metrics import METRICS, Scores, average, frame_stats, operating_points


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


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    truth = {"f1": frames_of(rng, 6), "f2": frames_of(rng, 5)}
    probs = {s: {k: predictions(rng, fr, s) for k, fr in truth.items()} for s in (0.0, 0.6)}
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
            "noise": [folds_of(truth, probs[0.0])],
            "same": [folds_of(truth, probs[0.6])],
        }
    }
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in ("good", "noise", "same")}}
    claims = [
        claim("good", ["noise"]),
        claim("noise", ["good"]),
        claim("good", ["same"]),
        claim("good", ["missing"]),
    ]
    paper["I"]["missing"] = {m: 1.0 for m in METRICS}
    v = evidence.evaluate_claims(claims, paper, stats, resamples=300)
    assert [x.verdict for x in v] == ["supported", "contradicted", "inconclusive", "not run"]
    assert v[0].low > 0 and v[1].high < 0 and v[2].low == v[2].high == 0
    assert v[0].ours > 20  # F1 points between a good predictor and noise


def test_approx_and_wins_claims(data):
    truth, probs = data
    stats = {"I": {"good": [folds_of(truth, probs[0.6])], "noise": [folds_of(truth, probs[0.0])]}}
    paper = {"I": {"good": {m: 55.0 for m in METRICS}, "noise": {m: 51.0 for m in METRICS}}}
    gain = evidence.evaluate_claims([claim("good", ["noise"], "approx", value=4.0)], paper, stats)
    assert gain[0].paper == pytest.approx(4.0)
    assert gain[0].verdict == "contradicted"  # the gain here is far larger than 4 points
    wins = evidence.evaluate_claims(
        [claim("good", ["noise"], "wins", count=4)], paper, stats, resamples=300
    )
    assert wins[0].paper == 5 and wins[0].verdict in ("supported", "inconclusive")
    assert wins[0].per_metric["f1"][1] > 0


def test_claims_file_names_known_approaches():
    from trip_exp.tables import paper_rows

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
    """Two seeds' runs: the value is their mean and the interval covers both."""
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
