"""Calibration of the evidence code: on frames simulated with a known truth (tests/sim.py), the
real `evidence.table_values` and `evidence.evaluate_claims` must give 95 % intervals that
cover the truth about 95 % of the time, and call a true difference of 0 "supported" at most
2.5 % of the time (docs/evidence.md, "Calibration").

Each replicate simulates one table (approaches x seeds x 48 test frames in 4 folds, frames
correlated within scenes of 4) and judges five claims on it:

- greater: A > B, a true difference of several points (coverage of that difference);
- null: A > Z, Z an approach of A's truth (coverage of 0; false support and contradiction);
- best_of_three: A > the best of Z, B and M (each competitor's interval covers its own
  difference; A ties the best, so "supported" is a false support);
- at_margin: A > M, M's truth exactly the equivalence margin below A's (false equivalence);
- a_a: A against A's own runs, seeds rotated (never supported or contradicted: the mean of
  the rotated differences is exactly 0).

`python tests/test_calibration.py` prints the grid's table (the slow test's settings);
`--unbiased-frames` measures it with the frames' bootstrap variance corrected for its
small-sample bias (few units a fold, as blocks leave), which the frame-dominated rows need.
"""

from __future__ import annotations

import math
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # sim.py, when run as a script

import sim  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from trip_exp.report import evidence  # noqa: E402
from trip_exp.scoring.metrics import METRICS  # noqa: E402

BASE, LOWER = 1.5, 1.3  # A's (and Z's) and B's effects: B about 5 F1 points below A
LEVEL = 0.95
ROTATED = "A_rotated"
GRID_SEEDS = (3, 5, 10)
REGIMES = {"seed-dominated": sim.SEED_DOMINATED, "frame-dominated": sim.FRAME_DOMINATED}
# TOST's calibration needs an SE well below the margin: only the precise setting has one.
EQUIVALENCE = dict(setting=sim.PRECISE, seeds=5, claims=("null", "at_margin"))
# Frames per resampling unit the calibration needs with scenes of 4 correlated frames: blocks
# of 1 or 2 undercover the frame-dominated settings, 8 overcover (docs/evidence.md).
CLUSTER = 4


def claim(cid: str, a: str, b: list[str], metric: str = "f1") -> dict:
    """A claim as `evidence.load_claims` gives it, the file's margin included."""
    return {"id": cid, "section": "sim", "words": cid, "kind": "greater", "table": "I",
            "metric": metric, "a": a, "b": b, "margin": evidence.MARGIN}  # fmt: skip


CLAIMS = [
    claim("greater", "A", ["B"]),
    claim("null", "A", ["Z"]),
    claim("best_of_three", "A", ["Z", "B", "M"]),
    claim("at_margin", "A", ["M"]),
    claim("a_a", "A", [ROTATED]),
]


@dataclass(frozen=True)
class Design:
    setting: sim.Setting
    seeds: int
    cluster: int = CLUSTER
    resamples: int = 200
    claims: tuple[str, ...] = tuple(c["id"] for c in CLAIMS)

    def label(self) -> str:
        frames = (
            ""
            if self.setting.frames == (12, 12, 12, 12)
            else (f" ({'/'.join(map(str, self.setting.frames))} frames)")
        )
        return f"{self.setting.name}{frames}, {self.seeds} seeds, cluster {self.cluster}"


def effects(design: Design) -> dict[str, float]:
    """Latent effects of the approaches the design's claims need."""
    names = {n for c in CLAIMS if c["id"] in design.claims for n in [c["a"], *c["b"]]}
    out = {"A": BASE, "B": LOWER, "Z": BASE}
    if "M" in names:
        out["M"] = sim.effect_for_difference(design.setting, BASE, -evidence.MARGIN)
    return {k: v for k, v in out.items() if k in names}


def truths(design: Design, draws: int = 4000) -> dict[str, float]:
    """The estimands: A's cell ("cell") and each approach's difference A - X, from
    `sim.truth` (cached; M's the very simulation that placed it at the margin). Z and A's
    rotated runs have A's truth exactly."""
    eff = effects(design)
    out = {"cell": float(sim.truth(design.setting, (BASE,), draws=draws)[0][0])}
    out |= {"Z": 0.0, ROTATED: 0.0}
    for k in ("B", "M"):
        if k in eff:
            out[k] = float(sim.truth(design.setting, (BASE, eff[k]), draws=draws)[2][1])
    return out


def replicate(design: Design, rng, seed: int) -> dict:
    """One simulated table judged by the real evidence code: A's cell interval, and per
    claim its verdict, its interval and each competitor's interval."""
    stats = sim.simulate(design.setting, effects(design), design.seeds, rng)
    stats[ROTATED] = stats["A"][1:] + stats["A"][:1]  # the same runs, paired one seed on
    claims = [c for c in CLAIMS if c["id"] in design.claims]
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in stats}}
    tv = evidence.table_values(stats, design.resamples, seed, design.cluster)
    verdicts = evidence.evaluate_claims(
        claims, paper, {"I": stats}, design.resamples, seed, {"I": tv}, design.cluster
    )
    cell = tv.ci["A"]["f1"]
    out = {"cell": cell.interval(), "cell_seed_share": cell.seed_var / cell.se**2}
    for c, v in zip(claims, verdicts, strict=True):
        out[c["id"]] = {
            "verdict": v.verdict,
            "interval": (v.low, v.high),
            "competitors": {k: (x["low"], x["high"]) for k, x in v.per_competitor.items()},
            "seed_share": v.seed_var / v.se**2 if v.se else math.nan,
        }
    return out


def run(design: Design, reps: int, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng([seed, design.seeds, design.cluster])
    # One BLAS thread: on shared cores its threads spin against each other (the resamples'
    # products ran 20x slower with two, measured under the pipeline's load).
    with threadpool_limits(1):
        return [replicate(design, rng, seed * 100_000 + r) for r in range(reps)]


def covers(interval: tuple[float, float], truth: float) -> bool:
    return interval[0] <= truth <= interval[1]


def summary(design: Design, results: list[dict], truth: dict[str, float]) -> dict[str, float]:
    """Coverage and verdict rates over the replicates (fractions)."""

    def rate(test) -> float:
        return float(np.mean([test(r) for r in results]))

    out = {"R": len(results), "cell": rate(lambda r: covers(r["cell"], truth["cell"]))}
    out["cell_seed_share"] = rate(lambda r: r["cell_seed_share"])
    ids = design.claims
    if "greater" in ids:
        out["greater"] = rate(lambda r: covers(r["greater"]["interval"], truth["B"]))
        out["greater_supported"] = rate(lambda r: r["greater"]["verdict"] == "supported")
        out["diff_seed_share"] = rate(lambda r: r["greater"]["seed_share"])
    if "null" in ids:
        out["null"] = rate(lambda r: covers(r["null"]["interval"], 0.0))
        out["null_supported"] = rate(lambda r: r["null"]["verdict"] == "supported")
        out["null_contradicted"] = rate(lambda r: r["null"]["verdict"] == "contradicted")
        out["null_equivalent"] = rate(lambda r: r["null"]["verdict"] == "equivalent")
    if "best_of_three" in ids:
        for k in ("Z", "B", "M"):
            out[f"best_{k}"] = rate(
                lambda r, k=k: covers(r["best_of_three"]["competitors"][k], truth[k])
            )
        out["best_supported"] = rate(lambda r: r["best_of_three"]["verdict"] == "supported")
    if "at_margin" in ids:
        out["margin_equivalent"] = rate(lambda r: r["at_margin"]["verdict"] == "equivalent")
    if "a_a" in ids:
        out["a_a_decided"] = rate(lambda r: r["a_a"]["verdict"] in ("supported", "contradicted"))
    return out


def binomial_sd(p: float, reps: int) -> float:
    return math.sqrt(p * (1 - p) / reps)


def coverage_keys(s: dict) -> list[str]:
    return [k for k in ("cell", "greater", "null", "best_Z", "best_B", "best_M") if k in s]


def check(s: dict, sds: float = 2.0) -> list[str]:
    """What fails the calibration: coverage outside 93-97 % or false support above 2.5 %,
    each beyond `sds` binomial sds of the replicates (R)."""
    reps, bad = s["R"], []
    cover_tol = sds * binomial_sd(LEVEL, reps)
    for k in coverage_keys(s):
        if not 0.93 - cover_tol <= s[k] <= 0.97 + cover_tol:
            bad.append(f"{k} coverage {s[k]:.3f}")
    for k in ("null_supported", "null_contradicted", "best_supported"):
        if k in s and s[k] > 0.025 + sds * binomial_sd(0.025, reps):
            bad.append(f"{k} {s[k]:.3f}")
    if "margin_equivalent" in s and s["margin_equivalent"] > 0.05 + sds * binomial_sd(0.05, reps):
        bad.append(f"margin_equivalent {s['margin_equivalent']:.3f}")
    if s.get("a_a_decided", 0) > 0:
        bad.append(f"A/A decided in {s['a_a_decided']:.3f}")
    return bad


# --- the tests ---------------------------------------------------------------------------------


def test_the_simulator_writes_what_scores_add_writes():
    """The histograms equal `Scores.add` on the same maps: probabilities inside the grid
    bins the simulator drew (mid-bin: a float32 grid point may round below its threshold),
    trip labels on its trip slots, objects on their pixels."""
    from trip_exp.scoring.metrics import GRID_STEPS, Scores

    setting = replace(sim.SEED_DOMINATED, frames=(3,), pixels=60)
    sep, n_obj = np.array([[1.0, 2.0, 0.5]]), np.array([1, 4, 2])
    pixels, objects, counts = sim.histograms(setting, sep, n_obj, np.random.default_rng(3),
                                             np.arange(3))  # fmt: skip
    trip, other = sim.draw_bins(setting, sep, np.random.default_rng(3))
    for j, n in enumerate(n_obj):
        k = n * sim.OBJECT_PIXELS
        bins = np.concatenate([trip[0, j, :k], other[0, j, : setting.pixels - k]])
        labels = np.arange(setting.pixels) < k
        masks = [np.arange(o * sim.OBJECT_PIXELS, (o + 1) * sim.OBJECT_PIXELS) for o in range(n)]
        prob = np.where(bins == GRID_STEPS, 1.0, (bins + 0.5) / GRID_STEPS)
        s = Scores().add(prob.astype(np.float32), labels, masks)
        assert np.array_equal(s.pixels, pixels[0, j]) and np.array_equal(s.objects, objects[0, j])
        assert s.n_objects == counts[0, j] == n


def test_the_truth_is_the_statistic_evidence_computes():
    """`sim.cell_statistic` (the truth's statistic, batched) equals `evidence.points` on the
    same runs' Folds."""
    rng = np.random.default_rng(5)
    stats = sim.simulate(sim.FRAME_DOMINATED, {"A": BASE}, 2, rng)
    for f in stats["A"]:
        names = sorted(f.folds)
        pixels = np.stack([f.folds[k]["pixels"].sum(0) for k in names])[None]
        objects = np.stack([f.folds[k]["objects"].sum(0) for k in names])[None]
        counts = np.array([[f.folds[k]["n_objects"].sum() for k in names]])
        ours = sim.cell_statistic(pixels, objects, counts)
        theirs = evidence.points(f, evidence.identity(f))
        for m in METRICS:
            assert ours[m][0] == pytest.approx(100 * theirs[m][0], abs=1e-9), m


FAST = Design(
    replace(sim.SEED_DOMINATED, frames=(8, 8, 8, 8)), seeds=3, resamples=50,
    claims=("null", "a_a"),
)  # fmt: skip
FAST_REPS = 200


def test_calibration_fast():
    """Seed-dominated, 3 seeds, 200 replicates, 50 resamples: A's cell and the null claim
    cover within 95 % +- 4 binomial sds (sd 1.5 %: 0.89-1.0), false support at most 2.5 %
    + 3 sds (sd 1.1 %: 5.8 %); A/A never decided."""
    results = run(FAST, FAST_REPS, seed=1)
    s = summary(FAST, results, truths(FAST, draws=1000))
    sd = binomial_sd(LEVEL, FAST_REPS)
    assert abs(s["cell"] - LEVEL) <= 4 * sd, s
    assert abs(s["null"] - LEVEL) <= 4 * sd, s
    assert s["null_supported"] <= 0.025 + 3 * binomial_sd(0.025, FAST_REPS), s
    assert s["a_a_decided"] == 0, s


@pytest.mark.slow
@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("seeds", GRID_SEEDS)
def test_calibration_grid(regime, seeds):
    d = Design(REGIMES[regime], seeds)
    s = summary(d, run(d, 400), truths(d))
    assert not check(s), (d.label(), s)


@pytest.mark.slow
def test_equivalence_calibration():
    """TOST with power: a true difference of 0 is called equivalent most of the time, one
    at the margin at most 5 % (+ 2 binomial sds) of the time."""
    d = Design(**EQUIVALENCE)
    s = summary(d, run(d, 400), truths(d))
    assert not check(s), (d.label(), s)
    assert s["null_equivalent"] > 0.5, s


# --- the printed table -------------------------------------------------------------------------

COLUMNS = [
    ("cell", "cell"), ("greater", "A>B"), ("null", "A>Z"), ("best_Z", "best:Z"),
    ("best_B", "best:B"), ("best_M", "best:M"), ("null_supported", "supp@0"),
    ("best_supported", "best supp@0"), ("null_equivalent", "equiv@0"),
    ("margin_equivalent", "equiv@margin"),
    ("a_a_decided", "A/A decided"), ("cell_seed_share", "seed share cell"),
    ("diff_seed_share", "seed share A-B"),
]  # fmt: skip


def table(rows: list[tuple[Design, dict]]) -> str:
    head = "| setting | R | " + " | ".join(h for _, h in COLUMNS) + " |"
    lines = [head, "|---|---:|" + "---:|" * len(COLUMNS)]
    for d, s in rows:
        cells = [f"{100 * s[k]:.1f}" if k in s else "" for k, _ in COLUMNS]
        lines.append(f"| {d.label()} | {s['R']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cpu_model() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def unbiased_frames() -> None:
    """Diagnostic (`--unbiased-frames`): the frames' bootstrap variance times U / (U - folds),
    the stratified bootstrap's small-sample bias removed (each fold's n units give (n - 1) /
    n of a mean's variance), patched into `intervals.estimate` for this process only."""
    from trip_exp.report import intervals

    plain = intervals.estimate

    def estimate(per_seed, resampled, n_units, n_folds):
        e = plain(per_seed, resampled, n_units, n_folds)
        return replace(e, frame_var=e.frame_var * n_units / max(n_units - n_folds, 1))

    intervals.estimate = estimate


def measured(d: Design, reps: int, start: float) -> tuple[Design, dict]:
    s = summary(d, run(d, reps), truths(d))
    print(f"  {d.label()}: {time.perf_counter() - start:.0f} s", flush=True)
    return d, s


def main(argv: list[str]) -> int:
    """`python tests/test_calibration.py [--reps R] [--cluster C ...] [--unbiased-frames]`:
    the grid's table (regimes x GRID_SEEDS) at each cluster."""
    import argparse

    parser = argparse.ArgumentParser(prog="python tests/test_calibration.py")
    parser.add_argument("--reps", type=int, default=400)
    parser.add_argument("--cluster", type=int, nargs="+", default=[CLUSTER])
    parser.add_argument("--seeds", type=int, nargs="*", default=list(GRID_SEEDS))
    parser.add_argument("--unbiased-frames", action="store_true", help=unbiased_frames.__doc__)
    parser.add_argument("--equivalence", action="store_true", help="add the TOST row")
    parser.add_argument("--regimes", nargs="*", default=list(REGIMES), choices=list(REGIMES))
    parser.add_argument("--frames", type=int, nargs="*", help="test frames per fold")
    args = parser.parse_args(argv)
    if args.unbiased_frames:
        unbiased_frames()
    start = time.perf_counter()
    for cluster in args.cluster:
        rows = []
        for name in args.regimes:
            setting = REGIMES[name]
            if args.frames:
                setting = replace(setting, frames=tuple(args.frames))
            for seeds in args.seeds:
                rows.append(measured(Design(setting, seeds, cluster), args.reps, start))
        if args.equivalence:
            rows.append(measured(Design(**EQUIVALENCE, cluster=cluster), args.reps, start))
        print(table(rows), flush=True)
        for d, s in rows:
            if bad := check(s):
                print(f"  {d.label()}: {'; '.join(bad)}")
    print(f"R = {args.reps}: binomial sd of a 95 % coverage "
          f"{100 * binomial_sd(LEVEL, args.reps):.1f} points, of a 2.5 % rate "
          f"{100 * binomial_sd(0.025, args.reps):.1f}; {time.strftime('%Y-%m-%d')}, "
          f"{cpu_model()}, {time.perf_counter() - start:.0f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
