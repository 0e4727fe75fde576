"""The paper's two kinds of figure: precision-recall curves, and trip IoU against trip object
detection, each with a circle at the max-F1 operating point (as in its Figs. 6-8)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

Curves = dict[str, np.ndarray]


def _best(curves: Curves) -> int:
    return int(np.argmax(curves["f1"]))


def _figure(title: str) -> tuple[Figure, plt.Axes]:
    fig, ax = plt.subplots(figsize=(5.0, 4.2), dpi=120)
    ax.set_title(title, fontsize=10)
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    return fig, ax


def _curve_figure(series: dict[str, Curves], x: str, y: str, title: str, legend: str) -> Figure:
    fig, ax = _figure(title)
    for label, c in series.items():
        (line,) = ax.plot(100 * c[x], 100 * c[y], label=label, lw=1.4)
        i = _best(c)
        ax.plot(100 * c[x][i], 100 * c[y][i], "o", mfc="none", ms=8, color=line.get_color())
    ax.set_xlabel(LABELS[x])
    ax.set_ylabel(LABELS[y])
    ax.legend(fontsize=7, loc=legend)
    fig.tight_layout()
    return fig


LABELS = {
    "recall": "Recall (%)",
    "precision": "Precision (%)",
    "trip_obj_det": "Trip object detection (%)",
    "trip_iou": "Trip IoU (%)",
}


def precision_recall(
    series: dict[str, Curves], title: str = "Precision-recall", trivial: float | None = None
) -> Figure:
    """`trivial`: the everything-is-trip predictor's precision (a fraction), drawn as the
    line every curve should stand above."""
    fig = _curve_figure(series, "recall", "precision", title, "upper right")
    if trivial is not None:
        ax = fig.axes[0]
        ax.axhline(100 * trivial, color="0.4", ls="--", lw=1, label="everything trip")
        ax.legend(fontsize=7, loc="upper right")
    return fig


def iou_vs_detection(series: dict[str, Curves], title: str = "Trip IoU vs object detection"):
    return _curve_figure(series, "trip_obj_det", "trip_iou", title, "upper left")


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


def curves_csv(curves: Curves) -> str:
    keys = list(curves)
    rows = [",".join(keys)]
    rows += [",".join(f"{curves[k][i]:.6g}" for k in keys) for i in range(len(curves[keys[0]]))]
    return "\n".join(rows) + "\n"


def close(fig: Figure) -> None:
    plt.close(fig)
