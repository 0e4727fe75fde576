"""Each claim's power under the design it was judged on, and the designs that would decide it:
the rows of `python -m trip_exp.report.power` (its doc says what each column means), of
`results/power.md` and of report.html's power section. Pure: from the verdicts alone."""

from __future__ import annotations

import math

from scipy import stats

from .intervals import POWER, Estimate, t_quantile
from .verdicts import EQUIVALENCE

SEEDS = tuple(range(3, 21))
FRAME_FACTORS = (1, 2, 4, 8)


def estimate_of(v) -> Estimate | None:
    """The claim's reported contrast as an `Estimate`, None when it has no interval (not run,
    or a `wins` claim, which counts metrics)."""
    if v.se is None or v.claim["kind"] == "wins":
        return None
    return Estimate(v.ours, v.seed_var, v.frame_var, v.n_seeds, v.n_units, v.n_folds)


def detects(e: Estimate, delta: float) -> bool:
    """80 % power for the 95 % two-sided test at a true difference `delta`: MDD <= delta."""
    return e.mdd() <= delta


def shows_equivalence(e: Estimate, margin: float) -> bool:
    """80 % power for TOST (the 90 % interval inside +-margin) when the true difference is 0:
    each one-sided test needs 90 %, so margin >= (t(0.95) + t(0.90)) SE."""
    z = t_quantile((1 + EQUIVALENCE) / 2, e.df)
    return margin >= (z + t_quantile(1 - (1 - POWER) / 2, e.df)) * e.se


def power_at(e: Estimate, delta: float) -> float:
    """Power of the 95 % two-sided test at a true difference `delta` (t approximation, the
    far tail left out)."""
    if e.se <= 0:
        return 1.0 if delta != 0 else 0.0
    crit = t_quantile(0.975, e.df)
    return float(stats.t.sf(crit - abs(delta) / e.se, e.df))


def seeds_needed(e: Estimate, ok) -> dict[int, int | None]:
    """Per frame multiple, the fewest seeds in SEEDS whose design passes `ok` (None: not even
    20). With one seed measured the seeds' variance is unknown, so no seed count is
    predicted."""
    if e.n_seeds < 2:
        return dict.fromkeys(FRAME_FACTORS)
    return {f: next((n for n in SEEDS if ok(e.scaled(n, f))), None) for f in FRAME_FACTORS}


def power_row(v, frames: int, cluster: int) -> dict:
    """One claim's design, SE split, MDD, power at the paper's difference and the designs
    that reach 80 % power (module doc)."""
    c = v.claim
    row = {"id": c["id"], "kind": c["kind"], "table": c["table"], "verdict": v.verdict,
           "paper": v.paper, "ours": v.ours, "seeds": v.n_seeds, "frames": frames,
           "units": v.n_units, "cluster": cluster, "note": ""}  # fmt: skip
    e = estimate_of(v)
    if e is None:
        row["note"] = (
            "power has no meaning: the claim counts metrics won, it is not one difference"
            if c["kind"] == "wins"
            else f"no interval ({v.verdict})"
        )
        return row
    var = e.se**2 or 1.0
    row |= {"se": e.se, "df": e.df, "seed_share": e.seed_var / var,
            "frame_share": e.frame_var / var, "mdd": e.mdd()}  # fmt: skip
    if c["kind"] == "approx":  # supported when the 90 % interval lies inside the band
        low, high = (float(x) for x in c["band"])
        row["power"] = None
        row["for_paper"] = seeds_needed(e, lambda x: shows_equivalence(x, (high - low) / 2))
        row["note"] = f"approx: the 90 % interval inside its band ({low:g}, {high:g}] at its centre"
        return row
    if v.paper > 0:
        row["power"] = power_at(e, v.paper)
        row["for_paper"] = seeds_needed(e, lambda x: detects(x, v.paper))
    else:
        row["power"], row["note"] = None, "the paper's own difference is not positive"
    margin = float(v.margin if v.margin is not None else c.get("margin", math.nan))
    row["margin"] = margin
    row["for_equivalence"] = seeds_needed(e, lambda x: shows_equivalence(x, margin))
    if e.n_seeds < 2:
        row["note"] = "one seed: seed variance not measured, no seed count predicted"
    return row


def power_rows(verdicts, frames: dict[str, int] | None = None, cluster: int = 1) -> list[dict]:
    """Every claim's `power_row` (for the HTML report: its verdicts suffice); `frames`:
    table -> test frames of its runs, when known (0 otherwise)."""
    return [power_row(v, (frames or {}).get(v.claim["table"], 0), cluster) for v in verdicts]


def _needed(row: dict, key: str) -> str:
    if key not in row:
        return ""
    return " / ".join(">20" if n is None else str(n) for n in row[key].values())


def _num(x, digits: int = 1) -> str:
    return "" if x is None else f"{x:.{digits}f}"


HEADER = (
    "claim", "verdict", "seeds x frames (units)", "SE (seed % / frame %)", "MDD", "paper",
    "power", "seeds for paper diff x1/x2/x4/x8", "seeds for equivalence x1/x2/x4/x8",
)  # fmt: skip


def cells(row: dict) -> list[str]:
    split = (
        f"{row['se']:.2f} ({100 * row['seed_share']:.0f} / {100 * row['frame_share']:.0f})"
        if "se" in row
        else ""
    )
    power = "" if row.get("power") is None else f"{100 * row['power']:.0f} %"
    design = f"{row['seeds']} x {row['frames']} ({row['units']})" if row["seeds"] else ""
    paper = f"{row['paper']:g} wins" if row["kind"] == "wins" else f"{row['paper']:+.1f}"
    return [row["id"], row["verdict"], design,
            split, _num(row.get("mdd")), paper, power,
            _needed(row, "for_paper"), _needed(row, "for_equivalence")]  # fmt: skip


def text_table(rows: list[dict]) -> str:
    """Fixed-width columns, then each row's note."""
    body = [list(HEADER)] + [cells(r) for r in rows]
    width = [max(len(line[i]) for line in body) for i in range(len(HEADER))]
    lines = ["  ".join(x.ljust(w) for x, w in zip(line, width, strict=True)) for line in body]
    lines += [f"{r['id']}: {r['note']}" for r in rows if r["note"]]
    return "\n".join(lines)


def markdown(rows: list[dict]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(cells(r)) + " |" for r in rows]
    lines += [""] + [f"- `{r['id']}`: {r['note']}" for r in rows if r["note"]]
    return "\n".join(lines) + "\n"


def test_frames(stats: dict) -> dict[str, int]:
    """Table -> the test frames of its runs (its first row's first seed: every row of a
    table is scored on the same frames)."""
    return {
        t: sum(len(f["n_objects"]) for f in next(iter(have.values()))[0].folds.values())
        for t, have in stats.items()
        if have
    }
