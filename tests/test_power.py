"""The power report (`trip_exp/report/power.py`) on simulated tables (tests/sim.py) judged by the
real evidence code: its rows, its seed counts, and that a predicted MDD shrinks with seeds and
frames and matches what a larger simulated design measures."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import sim
from threadpoolctl import threadpool_limits

from trip_exp.report import design, evidence, power
from trip_exp.report.tables import paper_rows
from trip_exp.report.verdicts import mdd_at
from trip_exp.scoring.metrics import METRICS

SETTING = replace(sim.FRAME_DOMINATED, frames=(8, 8, 8, 8))
TABLE2 = replace(sim.FRAME_DOMINATED, frames=(8,))  # one fold: the ground floor
RESAMPLES = 200


def simulated_verdicts(seed: int = 0, seeds: int = 3):
    """The committed claims judged on a simulated Table I and II: each approach's latent
    effect follows the paper's F1 (a point of F1 about 0.04 of effect)."""
    rng = np.random.default_rng(seed)
    rows = paper_rows()
    paper = {t: {r.key: r.paper for r in rows if r.table == t} for t in ("I", "II")}
    stats = {}
    for table, setting in (("I", SETTING), ("II", TABLE2)):
        eff = {k: 1.5 + 0.04 * (p["f1"] - 50) for k, p in paper[table].items()}
        stats[table] = sim.simulate(setting, eff, seeds, rng)
    with threadpool_limits(1):  # BLAS threads spin on shared cores
        verdicts = evidence.evaluate_claims(evidence.load_claims(), paper, stats, RESAMPLES, seed)
    return verdicts, {"I": sum(SETTING.frames), "II": sum(TABLE2.frames)}


@pytest.fixture(scope="module")
def judged():
    return simulated_verdicts()


def test_every_claim_has_a_row_and_wins_has_no_power(judged):
    verdicts, frames = judged
    rows = design.power_rows(verdicts, frames, evidence.CLUSTER)
    assert [r["id"] for r in rows] == [v.claim["id"] for v in verdicts]
    for r, v in zip(rows, verdicts, strict=True):
        assert r["seeds"] == 3 and r["frames"] == frames[v.claim["table"]]
        if v.claim["kind"] == "wins":
            assert "power has no meaning" in r["note"] and "mdd" not in r
            continue
        assert r["mdd"] == pytest.approx(v.mdd)
        assert r["seed_share"] + r["frame_share"] == pytest.approx(1)
        assert r["units"] == v.n_units == 32


def test_the_seed_counts_are_the_fewest_that_reach_80_percent(judged):
    """A count n for a frame multiple f: mdd_at(n, f) <= the paper's difference, and n - 1
    seeds (when >= 3) do not reach it; None: not even 20."""
    verdicts, frames = judged
    for v, r in zip(verdicts, design.power_rows(verdicts, frames), strict=True):
        if "for_paper" not in r or r["kind"] == "approx":
            continue
        for f, n in r["for_paper"].items():
            if n is None:
                assert mdd_at(v, 20, f) > v.paper
                continue
            assert mdd_at(v, n, f) <= v.paper
            if n > 3:
                assert mdd_at(v, n - 1, f) > v.paper


def test_the_predicted_mdd_shrinks_with_seeds_and_frames(judged):
    """More seeds: a smaller MDD at every frame multiple. More frames: a smaller SE always,
    and a smaller MDD from 5 seeds on. (At 3 seeds it may not: as the frames' share falls,
    Satterthwaite's df falls towards the seeds' 2, and t(0.975, 2) = 4.3 outweighs the SE.)"""
    verdicts, _ = judged
    for v in verdicts:
        if v.se is None:
            continue
        e = design.estimate_of(v)
        for f in design.FRAME_FACTORS:
            by_seeds = [mdd_at(v, n, f) for n in design.SEEDS]
            assert all(a > b for a, b in pairs(by_seeds)), (v.claim["id"], f)
        for n in design.SEEDS:
            assert all(a > b for a, b in pairs([e.scaled(n, f).se for f in design.FRAME_FACTORS]))
            if n >= 5:
                by_frames = [mdd_at(v, n, f) for f in design.FRAME_FACTORS]
                assert all(a > b for a, b in pairs(by_frames)), (v.claim["id"], n)


def pairs(xs: list) -> zip:
    return zip(xs, xs[1:], strict=False)


def test_the_prediction_matches_a_larger_simulated_design():
    """The SE^2 that 3 seeds on 8 frames a fold predict for 6 seeds on 16 (the variance
    components scaled) matches, on average over replicates, the SE^2 measured there, and the
    variance of the difference itself over those replicates (independent frames: rho 0)."""
    claim = evidence.load_claims()[3]  # hha_beats_depth_alone: none-hha - none-d
    paper = {"I": {k: {m: 50.0 for m in METRICS} for k in ("none-hha", "none-d")}}
    eff = {"none-hha": 1.5, "none-d": 1.2}
    setting = replace(SETTING, rho=0.0)

    def judge(setting, seeds, reps, rng):
        for r in range(reps):
            stats = {"I": sim.simulate(setting, eff, seeds, rng)}
            with threadpool_limits(1):
                yield evidence.evaluate_claims([claim], paper, stats, 100, r)[0]

    rng = np.random.default_rng(7)
    predicted = np.mean(
        [design.estimate_of(v).scaled(6, 2).se ** 2 for v in judge(setting, 3, 30, rng)]
    )
    big = list(judge(setting.with_frames(2), 6, 30, rng))
    measured = np.mean([v.se**2 for v in big])
    spread = np.var([v.ours for v in big], ddof=1)  # sd of a 30-sample variance: 26 %
    assert predicted == pytest.approx(measured, rel=0.25), (predicted, measured)
    assert predicted == pytest.approx(spread, rel=0.6), (predicted, spread)


def test_the_command_prints_the_table_and_writes_json_and_markdown(
    judged, monkeypatch, tmp_path, capsys
):
    monkeypatch.setattr(power, "load_verdicts", lambda *args: (*judged, {}))
    args = ["--tracking-uri", "sqlite:////nowhere/mlflow.db", "--experiment", "dvc-cpu"]
    assert power.main([*args, "--out", str(tmp_path / "power.json")]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("claim") and "MDD" in out.splitlines()[0]
    assert "colour_fcn_beats_tripnet: power has no meaning" in out
    rows = json.loads((tmp_path / "power.json").read_text())
    assert {r["id"] for r in rows} == {c["id"] for c in evidence.load_claims()}
    assert power.main([*args, "--out", str(tmp_path / "power.md")]) == 0
    md = (tmp_path / "power.md").read_text()
    assert md.startswith("| claim | verdict |") and "`colour_fcn_beats_tripnet`" in md


def test_the_command_reads_a_store_as_the_report_does(tmp_path, capsys):
    """A small store (depth and HHA alone, 3 seeds, 2 folds each with its frame statistics,
    one receipt naming the runs) gives the one claim between them its design and power, and
    every other claim says it did not run."""
    from test_report import add_run

    from trip_exp.tracking.runs import Tracker

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "dvc-cpu")
    small = replace(SETTING, frames=(8, 8))  # two folds: fewer runs to log
    stats = sim.simulate(small, {"none-hha": 1.6, "none-d": 1.2}, 3, np.random.default_rng(2))
    ids = []
    for (fusion, modality), key in ((("none", "hha"), "none-hha"), (("none", "d"), "none-d")):
        for seed, folds in enumerate(stats[key]):
            ids.append(add_run(tracker, fusion, modality, 0.4, val_loss=0.2, seed=seed))
            for name, arrays in folds.folds.items():
                with tracker.run(f"{key}/{name}", {"fold": name, "level": "fold"}, ids[-1]) as fid:
                    np.savez(tmp_path / "frame_stats.npz", **arrays)
                    tracker.client.log_artifact(fid, str(tmp_path / "frame_stats.npz"))
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "none.json").write_text(json.dumps({"runs": ids}))
    args = ["--tracking-uri", uri, "--experiment", "dvc-cpu", "--receipts", str(tmp_path / "runs")]
    more = ["--resamples", "200", "--clusters", "1", "4", "--out", str(tmp_path / "p.json")]
    assert power.main([*args, *more]) == 0
    rows = {r["id"]: r for r in json.loads((tmp_path / "p.json").read_text())}
    alone = rows["hha_beats_depth_alone"]
    assert (alone["seeds"], alone["frames"], alone["units"]) == (3, 16, 16)
    assert alone["mdd"] > 0 and set(alone["for_paper"]) == {"1", "2", "4", "8"}
    assert rows["fusion_beats_single"]["note"] == "no interval (not run)"
    out = capsys.readouterr().out
    blocks = out.split("frames' SE (units) by block size: 1 frames, 4 frames\n")[1]
    assert blocks.startswith("hha_beats_depth_alone: ") and "(16)" in blocks and "(4)" in blocks
    print(out)
