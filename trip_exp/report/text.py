"""The report's words: the claims as Markdown and CSV, each seed's values as CSV, and the
tables' note on seeds and on nets that did not learn. What an interval covers is said in one
sentence, `INTERVAL_SENTENCE`, wherever an interval is shown (tables, claims, report.html,
README, docs/evidence.md)."""

from __future__ import annotations

import math

from trip_exp.scoring.metrics import METRICS

from .evidence import LEARNED_RATIO, THRESHOLD
from .tables import Row

INTERVAL_SENTENCE = (
    "95 % interval for the expected value over training seeds and test frames, the starting "
    "nets held fixed (t interval, Satterthwaite df; seeds' and frames' variance)"
)


def seed_counts(rows: list[Row]) -> str:
    """The seeds per approach among the rows that ran: "3", or "1-3" when they differ."""
    counts = sorted({len(r.seeds) for r in rows if r.run is not None})
    return str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"


def not_learned(rows: list[Row]) -> list[str]:
    return [r.title for r in rows if r.learned is False]


def seeds_note(rows: list[Row]) -> str:
    """What the intervals cover, by the number of seeds the rows ran with; and which rows
    did not learn."""
    n = seed_counts(rows)
    if n == "1":
        text = (
            " One seed per approach: seed variance is not measured, so the intervals cover the "
            "choice of test frames only; a rerun with another seed can move a row by more."
        )
    else:
        text = (
            f" {n} seeds per approach: ours is the seed mean ± the seeds' sd (where one run "
            "lands); the interval is how well the expected value is known."
        )
    if idle := not_learned(rows):
        text += (
            f" **Not clearly above the trivial predictor (the F1 interval reaches below "
            f"{LEARNED_RATIO:g}x its F1: a seed, or all, did not learn): {', '.join(idle)}; no "
            "claim is judged on them.**"
        )
    return text


def claims_intro(verdicts) -> str:
    seeds = max((v.seeds for v in verdicts), default=0)
    over = (
        f"{seeds} seeds, paired by index (A's seed i against B's seed i)"
        if seeds > 1
        else "one seed: seed variance not measured"
    )
    margin = next((v.margin for v in verdicts if v.margin is not None), 1.5)
    resamples = max((v.resamples for v in verdicts), default=0)
    errors = [v.mc_error for v in verdicts if v.mc_error is not None]
    mc_text = (
        "not estimated (too few resamples)"
        if any(math.isnan(x) for x in errors)
        else f"at most {max(errors, default=0.0):.3f} point"
    )
    return (
        "Each claim of the paper's results section (`report/claims.yaml`) as a difference in "
        f"percentage points between approaches at their max-F1 points ({over}): the paper's; "
        f"ours, the mean of the per-seed differences, with its {INTERVAL_SENTENCE}; whether "
        "that interval excludes the paper's difference; the minimum detectable difference "
        "(MDD) at 80 % power with these seeds and frames; at how many seeds the difference "
        "holds on its own (descriptive); P(a run of A beats a run of B) over all pairs of "
        "their seeds (ties half) with an approximate 95 % percentile interval. Against "
        '"the best of" several, the difference shown is against the one with the highest '
        "point estimate (vs), and the claim is judged against each. Verdicts: **supported** "
        "when the 95 % interval lies above 0 (against every competitor; false support at "
        "most 2.5 %); **contradicted** when it lies below 0 (against some competitor at the "
        "Bonferroni level 1 - 0.05/k; at most 2.5 %); **equivalent** when the 90 % interval "
        f"lies inside ±{margin:g} points, the paper's smallest claimed difference (and no "
        f"competitor's 90 % lower bound is below -{margin:g}; false equivalence at most 5 % "
        "when the true difference is at least that); supported and contradicted take "
        "precedence; **inconclusive** otherwise; **withheld** when an approach of the claim "
        f"did not learn (F1 not clearly above {LEARNED_RATIO:g}x the everything-is-trip "
        "predictor's). An `approx` claim is supported when its 90 % interval lies inside "
        "the differences its words allow (its band), contradicted when its 95 % interval "
        "lies wholly outside; `wins` counts the metrics whose 95 % interval lies above 0 "
        "(clear wins) or below (clear losses). Each claim has its own 2.5 % false-support "
        "rate: over the 10 claims the chance of at least one false support is at most 25 % "
        f"(no adjustment across claims). {resamples} frame resamples, stratified by fold; "
        f"Monte Carlo error of the interval ends {mc_text}."
    )


def claim_cells(v) -> dict[str, str]:
    """A verdict's cells as text: paper, ours, excluded, MDD, holds, P(A > B), and a note."""
    c, note = v.claim, ""
    out = {"holds": f"{v.holds} of {v.seeds}" if v.seeds else "", "p_better": ""}
    if c["kind"] == "wins":
        out["paper"] = f"{v.paper:.0f} of 5"
        out["ours"] = "" if v.ours is None else f"{v.ours:.0f} of 5 ({v.detail})"
        out["excluded"] = out["mdd"] = "n/a" if v.ours is not None else ""
        note = "the paper's own table disagrees" if v.paper < c["count"] else ""
        return out | {"note": note}
    out["paper"] = f"{v.paper:+.1f}"
    if c["kind"] == "approx":
        low, high = c["band"]
        note = f"claimed ~{c['value']:+.1f}, allowed ({low:+.0f}, {high:+.0f}]"
    elif v.paper <= 0:
        note = "the paper's own table disagrees"
    if v.ours is None:
        return out | {"ours": "", "excluded": "", "mdd": "", "note": note}
    versus = f" vs {v.versus}" if len(c["b"]) > 1 and c["kind"] != "mean_greater" else ""
    out["ours"] = f"{v.ours:+.1f} [{v.low:+.1f}, {v.high:+.1f}]{versus}"
    out["excluded"] = "yes" if v.paper_excluded else "no"
    out["mdd"] = f"{v.mdd:.1f}"
    if v.p_better is not None:
        out["p_better"] = f"{v.p_better:.2f} [{v.p_better_low:.2f}, {v.p_better_high:.2f}]"
    return out | {"note": note}


def claims_md(verdicts) -> str:
    lines = [
        "### The paper's claims, checked",
        "",
        claims_intro(verdicts),
        "",
        "| Claim | Section | Comparison | Paper | Ours [95 % interval] | Paper excluded "
        "| MDD (80 %) | Holds at | P(a run of A beats a run of B) [approx. 95 %] | Verdict |",
        "|---|---|---|---:|---:|---|---:|---:|---:|---|",
    ]
    for v in verdicts:
        c, t = v.claim, claim_cells(v)
        paper = t["paper"] + (f" ({t['note']})" if t["note"] else "")
        verdict = f"**{v.verdict}**" + (f" ({v.detail})" if v.verdict == "withheld" else "")
        lines.append(
            f"| {c['words']} | {c['section']} | {comparison(c)} | {paper} | {t['ours']} "
            f"| {t['excluded']} | {t['mdd']} | {t['holds']} | {t['p_better']} | {verdict} |"
        )
    return "\n".join(lines) + "\n"


def comparison(c: dict) -> str:
    """What the difference is, in words: against each of a group, or a mean of pairs."""
    metric = c.get("metric", "")
    a, b = c["a"], c["b"]
    if c["kind"] == "mean_greater":
        pairs = ", ".join(f"{x} - {y}" for x, y in zip(a, b, strict=True))
        return f"{metric}: mean of {pairs}"
    if c["kind"] == "wins":
        return f"{a} - {b[0]} on each of the 5 metrics; wins needed: {c['count']}"
    if len(b) == 1:
        return f"{metric}: {a} - {b[0]}"
    return f"{metric}: {a} - each of {', '.join(b)} (shown: vs the highest)"


CSV_HEAD = (
    "id,section,kind,metric,a,b,versus,paper,ours,ci_low,ci_high,ci90_low,ci90_high,se,df,"
    "seed_var,frame_var,mdd,paper_excluded,mc_error,seeds,holds,per_seed,p_better,"
    "p_better_low,p_better_high,verdict"
)


def claims_csv(verdicts) -> str:
    """claims.csv: a row per claim; `per_seed` the paired differences d_i, `;`-separated."""

    def num(x, digits: int = 2) -> str:
        return "" if x is None else f"{x:.{digits}f}"

    lines = [CSV_HEAD]
    for v in verdicts:
        c = v.claim
        vals = [
            c["id"],
            c["section"],
            c["kind"],
            c.get("metric", "all"),
            "+".join([c["a"]] if isinstance(c["a"], str) else c["a"]),
            "+".join([c["b"]] if isinstance(c["b"], str) else c["b"]),
            v.versus,
            f"{v.paper:.2f}",
            *(num(x) for x in (v.ours, v.low, v.high, v.low90, v.high90, v.se, v.df)),
            *(num(x, 3) for x in (v.seed_var, v.frame_var)),
            num(v.mdd),
            "" if v.paper_excluded is None else str(v.paper_excluded).lower(),
            num(v.mc_error, 3),
            str(v.seeds),
            str(v.holds),
            ";".join(f"{d:+.2f}" for d in v.per_seed),
            *(num(x, 3) for x in (v.p_better, v.p_better_low, v.p_better_high)),
            v.verdict,
        ]
        lines.append(",".join(vals))
    return "\n".join(lines) + "\n"


def per_seed_csv(rows: list[Row], values: dict) -> str:
    """results/per_seed.csv: every metric (percent) and the max-F1 threshold of every row at
    every seed, each seed's run on all its test frames; `values`: table -> TableValues."""
    lines = ["table,approach,seed,run_id,metric,value"]
    for r in rows:
        tv = values.get(r.table)
        if tv is None or r.key not in tv.per_seed:
            continue
        for run, point in zip(r.seeds, tv.per_seed[r.key], strict=True):
            seed = run.data.tags.get("seed", "")
            for m in (*METRICS, THRESHOLD):
                value = f"{point[m]:.3f}" if m == THRESHOLD else f"{point[m]:.4f}"
                lines.append(f"{r.table},{r.key},{seed},{run.info.run_id},{m},{value}")
    return "\n".join(lines) + "\n"
