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


def precision_recall(series: dict[str, Curves], title: str = "Precision-recall") -> Figure:
    fig, ax = _figure(title)
    for label, c in series.items():
        (line,) = ax.plot(100 * c["recall"], 100 * c["precision"], label=label, lw=1.4)
        i = _best(c)
        ax.plot(
            100 * c["recall"][i],
            100 * c["precision"][i],
            "o",
            mfc="none",
            ms=8,
            color=line.get_color(),
        )
    ax.set_xlabel("Recall (%)")
    ax.set_ylabel("Precision (%)")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def iou_vs_detection(series: dict[str, Curves], title: str = "Trip IoU vs object detection"):
    fig, ax = _figure(title)
    for label, c in series.items():
        (line,) = ax.plot(100 * c["trip_obj_det"], 100 * c["trip_iou"], label=label, lw=1.4)
        i = _best(c)
        ax.plot(
            100 * c["trip_obj_det"][i],
            100 * c["trip_iou"][i],
            "o",
            mfc="none",
            ms=8,
            color=line.get_color(),
        )
    ax.set_xlabel("Trip object detection (%)")
    ax.set_ylabel("Trip IoU (%)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def curves_csv(curves: Curves) -> str:
    keys = list(curves)
    rows = [",".join(keys)]
    rows += [",".join(f"{curves[k][i]:.6g}" for k in keys) for i in range(len(curves[keys[0]]))]
    return "\n".join(rows) + "\n"


def close(fig: Figure) -> None:
    plt.close(fig)
