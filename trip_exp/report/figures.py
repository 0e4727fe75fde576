"""The report's own figures: the claims' forest plot and Table I's seeds."""

from __future__ import annotations

from matplotlib.figure import Figure

from trip_exp.scoring.plots import plt  # the Agg backend, chosen there

VERDICT_COLOURS = {  # Okabe-Ito: told apart by colour-blind readers too
    "supported": "#009E73",
    "contradicted": "#D55E00",
    "inconclusive": "#0072B2",
    "withheld": "#999999",
    "not run": "#999999",
}


def claims_forest(verdicts) -> Figure:
    """Each claim's difference (points): ours with its interval, each seed's own value as a
    dot, the paper's as a cross, 0 marked; coloured by verdict. `wins` claims count metrics,
    not points, and are left out."""
    shown = [v for v in verdicts if v.claim["kind"] != "wins"]
    fig, ax = plt.subplots(figsize=(7.0, 0.55 * len(shown) + 1.4), dpi=120)
    for y, v in enumerate(reversed(shown)):
        colour = VERDICT_COLOURS.get(v.verdict, "#999999")
        if v.ours is not None:
            ax.plot([v.low, v.high], [y, y], color=colour, lw=2.5, solid_capstyle="butt")
            ax.plot(v.ours, y, "o", color=colour, ms=7)
            ax.plot(v.per_seed, [y + 0.18] * len(v.per_seed), ".", color="0.2", ms=5)
        ax.plot(v.paper, y, "x", color="black", ms=7, mew=1.5)
    ax.axvline(0, color="0.3", lw=1)
    ax.set_yticks(range(len(shown)))
    ax.set_yticklabels([_claim_label(v) for v in reversed(shown)], fontsize=7)
    ax.set_xlabel("difference (percentage points)")
    ax.grid(axis="x", alpha=0.3)
    handles = [
        plt.Line2D([], [], color=c, lw=2.5, marker="o", label=name)
        for name, c in VERDICT_COLOURS.items()
        if name != "not run" and any(v.verdict == name for v in shown)
    ]
    handles += [
        plt.Line2D([], [], color="0.2", ls="", marker=".", label="one seed"),
        plt.Line2D([], [], color="black", ls="", marker="x", label="paper"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="lower right")
    ax.set_title("The paper's claims: ours [95 %], each seed, the paper's", fontsize=10)
    fig.tight_layout()
    return fig


def _claim_label(v) -> str:
    return f"{v.claim['id'].replace('_', ' ')} ({v.verdict})"


def seeds_figure(rows, trivial_f1: float | None) -> Figure:
    """Table I's F1 per approach: each seed as a dot, the seed mean, its interval; the
    everything-is-trip predictor as a line."""
    fig, ax = plt.subplots(figsize=(6.0, 0.4 * len(rows) + 1.4), dpi=120)
    for y, r in enumerate(reversed(rows)):
        lo, hi = r.ci["f1"]
        ax.plot([lo, hi], [y, y], color="#0072B2", lw=2.5, solid_capstyle="butt")
        ax.plot(r.ours("f1"), y, "o", color="#0072B2", ms=7)
        ax.plot(r.seed_f1, [y + 0.2] * len(r.seed_f1), ".", color="0.2", ms=6)
    if trivial_f1 is not None:
        ax.axvline(trivial_f1, color="#D55E00", ls="--", lw=1.2)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([" ".join(r.label) for r in reversed(rows)], fontsize=7)
    ax.set_xlabel("F1 (%)")
    ax.set_xlim(0, 100)
    ax.grid(axis="x", alpha=0.3)
    handles = [
        plt.Line2D([], [], color="#0072B2", lw=2.5, marker="o", label="seed mean [95 %]"),
        plt.Line2D([], [], color="0.2", ls="", marker=".", label="one seed"),
        plt.Line2D([], [], color="#D55E00", ls="--", label="everything trip"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="lower right")
    ax.set_title("Table I: F1 over seeds", fontsize=10)
    fig.tight_layout()
    return fig
