"""The paper's two kinds of figure: precision-recall curves, and trip IoU against trip object
detection, each with a circle at the max-F1 operating point (as in its Figs. 6-8). Every run
logs them and the report draws Tables I and II's from them; they change no number."""

from __future__ import annotations

import logging

import matplotlib

matplotlib.use("Agg")
# Its font cache is built once per machine with an INFO line ("generated new fontManager"):
# library noise in every first job's log.
logging.getLogger("matplotlib.font_manager").setLevel(logging.WARNING)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

Curves = dict[str, np.ndarray]
# Okabe and Ito's colour-blind-safe palette (grey and brown, which looked alike, are not in it);
# past its eight colours the curves repeat them dashed.
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#000000", "#F0E442")
STYLES = ("-", "--", ":")


def _best(curves: Curves) -> int:
    return int(np.argmax(curves["f1"]))


def _figure(title: str) -> tuple[Figure, plt.Axes]:
    fig, ax = plt.subplots(figsize=(5.0, 4.2), dpi=120)
    ax.set_title(title, fontsize=10)
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    return fig, ax


Styles = dict[str, tuple[str, str]]  # curve label -> (colour, line style)


def _curve_figure(
    series: dict[str, Curves], x: str, y: str, title: str, legend: str, styles: Styles | None
) -> Figure:
    fig, ax = _figure(title)
    for n, (label, c) in enumerate(series.items()):
        colour, style = PALETTE[n % len(PALETTE)], STYLES[n // len(PALETTE) % len(STYLES)]
        colour, style = (styles or {}).get(label, (colour, style))
        # The max-F1 circle drawn by the curve's own artist, so the legend shows it too.
        ax.plot(
            100 * c[x],
            100 * c[y],
            label=label,
            lw=1.4,
            color=colour,
            ls=style,
            marker="o",
            markevery=[_best(c)],
            mfc="none",
            ms=8,
        )
    ax.set_xlabel(LABELS[x])
    ax.set_ylabel(LABELS[y])
    _legend(ax, legend)
    fig.tight_layout()
    return fig


def _legend(ax: plt.Axes, loc: str) -> None:
    ax.legend(fontsize=7, loc=loc, title="o: max-F1 point", title_fontsize=7)


LABELS = {
    "recall": "Recall (%)",
    "precision": "Precision (%)",
    "trip_obj_det": "Trip object detection (%)",
    "trip_iou": "Trip IoU (%)",
}


def precision_recall(
    series: dict[str, Curves],
    title: str = "Precision-recall",
    trivial: float | None = None,
    styles: Styles | None = None,
) -> Figure:
    """`trivial`: the everything-is-trip predictor's precision (a fraction), drawn as the
    line every curve should stand above. `styles`: a colour and line style per curve."""
    fig = _curve_figure(series, "recall", "precision", title, "upper right", styles)
    if trivial is not None:
        ax = fig.axes[0]
        ax.axhline(100 * trivial, color="0.4", ls="-.", lw=1, label="everything trip")
        _legend(ax, "upper right")
    return fig


def iou_vs_detection(
    series: dict[str, Curves],
    title: str = "Trip IoU vs object detection",
    styles: Styles | None = None,
):
    return _curve_figure(series, "trip_obj_det", "trip_iou", title, "upper left", styles)


def curves_csv(curves: Curves) -> str:
    keys = list(curves)
    rows = [",".join(keys)]
    rows += [",".join(f"{curves[k][i]:.6g}" for k in keys) for i in range(len(curves[keys[0]]))]
    return "\n".join(rows) + "\n"


def close(fig: Figure) -> None:
    plt.close(fig)
