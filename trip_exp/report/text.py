"""The report's words: the claims as Markdown and CSV, and the tables' note on seeds and on
nets that did not learn."""

from __future__ import annotations

from .evidence import LEARNED_RATIO
from .tables import Row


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
            f" {n} seeds per approach: ours is the seed mean ± the seeds' sd, and the interval a "
            "two-level bootstrap (seeds and test frames), the uncertainty of that mean."
        )
    if idle := not_learned(rows):
        text += (
            f" **Not clearly above the trivial predictor (the F1 interval reaches below "
            f"{LEARNED_RATIO:g}x its F1: a seed, or all, did not learn): {', '.join(idle)}; no "
            "claim is judged on them.**"
        )
    return text


def claims_md(verdicts) -> str:
    seeds = max((v.seeds for v in verdicts), default=0)
    over = (
        f"a two-level paired bootstrap over the {seeds} seeds and the test frames"
        if seeds > 1
        else "a paired bootstrap over the test frames (one seed: seed variance not measured)"
    )
    lines = [
        "### The paper's claims, checked",
        "",
        "Each claim of the paper's results section (`report/claims.yaml`) as a difference in "
        "percentage points between approaches at their max-F1 points (seed means): the "
        f"paper's, ours with its 95 % interval from {over} ({RESAMPLES_TEXT}), at how many "
        "seeds it holds on its own, and P(A > B), the chance that a run of A beats a run of B "
        "(over all pairs of their seeds). Verdict: supported (interval above 0 and holding at "
        "every seed), contradicted (below 0 and at no seed), inconclusive otherwise, withheld "
        f"when an approach of the claim did not learn (F1 not clearly above {LEARNED_RATIO:g}x "
        "the everything-is-trip predictor's). An `approx` claim is supported when its interval "
        "lies inside the differences its words allow (its band), contradicted when it lies "
        "wholly outside; `wins` counts the metrics whose interval is above 0.",
        "",
        "| Claim | Section | Comparison | Paper | Ours [95 % CI] | Holds at | P(A > B) | Verdict |",
        "|---|---|---|---:|---:|---:|---:|---|",
    ]
    for v in verdicts:
        c = v.claim
        paper_note = ""
        if c["kind"] == "wins":
            paper = f"{v.paper:.0f} of 5"
            ours = "" if v.ours is None else f"{v.ours:.0f} of 5 ({v.detail})"
            paper_note = " (the paper's own table disagrees)" if v.paper < c["count"] else ""
        else:
            paper = f"{v.paper:+.1f}"
            ours = "" if v.ours is None else f"{v.ours:+.1f} [{v.low:+.1f}, {v.high:+.1f}]"
            if c["kind"] == "approx":
                low, high = c["band"]
                paper += f" (claimed ~{c['value']:+.1f}, allowed ({low:+.0f}, {high:+.0f}])"
            elif v.paper <= 0:
                paper_note = " (the paper's own table disagrees)"
        holds = f"{v.holds} of {v.seeds}" if v.seeds else ""
        p_better = "" if v.p_better is None else f"{v.p_better:.2f}"
        verdict = f"**{v.verdict}**" + (f" ({v.detail})" if v.verdict == "withheld" else "")
        lines.append(
            f"| {c['words']} | {c['section']} | {comparison(c)} | {paper}{paper_note} | {ours} "
            f"| {holds} | {p_better} | {verdict} |"
        )
    return "\n".join(lines) + "\n"


def comparison(c: dict) -> str:
    """What the difference is, in words: against the best of a group, or a mean of pairs."""
    metric = c.get("metric", "")
    a, b = c["a"], c["b"]
    if c["kind"] == "mean_greater":
        pairs = ", ".join(f"{x} - {y}" for x, y in zip(a, b, strict=True))
        return f"{metric}: mean of {pairs}"
    if c["kind"] == "wins":
        return f"{a} - {b[0]} on each of the 5 metrics; wins needed: {c['count']}"
    if len(b) == 1:
        return f"{metric}: {a} - {b[0]}"
    return f"{metric}: {a} - the best of {', '.join(b)} (in every resample)"


def claims_csv(verdicts) -> str:
    head = "id,section,kind,metric,a,b,paper,ours,ci_low,ci_high,seeds,holds,p_better,verdict"
    lines = [head]
    for v in verdicts:
        c = v.claim
        vals = [
            c["id"],
            c["section"],
            c["kind"],
            c.get("metric", "all"),
            "+".join([c["a"]] if isinstance(c["a"], str) else c["a"]),
            "+".join([c["b"]] if isinstance(c["b"], str) else c["b"]),
            f"{v.paper:.2f}",
            *("" if x is None else f"{x:.2f}" for x in (v.ours, v.low, v.high)),
            str(v.seeds),
            str(v.holds),
            "" if v.p_better is None else f"{v.p_better:.3f}",
            v.verdict,
        ]
        lines.append(",".join(vals))
    return "\n".join(lines) + "\n"


RESAMPLES_TEXT = "1000 resamples, stratified by fold"
