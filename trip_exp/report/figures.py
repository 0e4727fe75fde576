"""The report's own figures: the claims' forest plot and Table I's seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from trip_exp.tracking.plots import PALETTE, plt  # the Agg backend, chosen there
from trip_exp.tracking.runs import TRAIN_LOSS, VAL_LOSS

from .tables import Row, trivial_values

VERDICT_COLOURS = {  # Okabe-Ito: told apart by colour-blind readers too
    "supported": "#009E73",
    "contradicted": "#D55E00",
    "inconclusive": "#0072B2",
    "equivalent": "#CC79A7",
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


# Exploratory rows' dashes (a paper row is solid or dashed), a new one for each of an
# approach's variants, so a variant reads apart from its paper row without colour too.
VARIANT_DASHES = ((0, (1, 1.5)), (0, (5, 1.5, 1, 1.5, 1, 1.5)), (0, (1, 3)), (0, (8, 2, 1, 2)))
HUES = tuple(PALETTE[i] for i in (0, 1, 2, 4, 3, 5))  # blue, orange, green, purple, ...


def single_stream(row: Row) -> bool:
    from trip_exp.approaches import get

    return get(row.fusion).streams == 1


def line_styles(sel: list[Row], hue_of, dashed_of) -> dict[str, tuple]:
    """A colour per `hue_of(row)`, solid or dashed by `dashed_of(row)` for the paper's rows,
    and a dash pattern of its own for each exploratory row (`Row.reported`)."""
    hues = list(dict.fromkeys(hue_of(r) for r in sel))
    colour = {h: HUES[i % len(HUES)] for i, h in enumerate(hues)}
    extra = {h: 0 for h in hues}
    styles = {}
    for r in sel:
        hue = hue_of(r)
        style = "--" if dashed_of(r) else "-"
        if not r.reported:
            style = VARIANT_DASHES[extra[hue] % len(VARIANT_DASHES)]
            extra[hue] += 1
        styles[" ".join(r.label)] = (colour[hue], style)
    return styles


def figures(curves: dict[str, dict], rows: list[Row], out: Path) -> list[Path]:
    """The paper's figures from Table I's rows. A variant's label names its settings
    (`Row.label`) and its line has a dash pattern of its own."""
    from trip_exp.tracking import plots

    table1 = [r for r in rows if r.table == "I" and r.key in curves]
    single = [r for r in table1 if single_stream(r)]
    fusion = [r for r in table1 if not single_stream(r)]
    # One colour per modality without fusion; per fusion with it, solid for RGB-D and dashed
    # for RGB-HHA, so pairs read at once.
    plain = line_styles(single, lambda r: r.modality, lambda r: False)
    paired = line_styles(fusion, lambda r: r.fusion, lambda r: r.modality == "hha")
    pr, iou = plots.precision_recall, plots.iou_vs_detection
    specs = [
        ("fig_pr_nonfusion", pr, single, plain, "Precision-recall, no fusion"),
        ("fig_pr_fusion", pr, fusion, paired, "Precision-recall, fusion"),
        ("fig_iou_objdet", iou, fusion, paired, "Trip IoU vs trip object detection, fusion"),
    ]
    floor = trivial_values([r for r in rows if r.table == "I"])
    made = []
    for name, make, sel, styles, title in specs:
        if not sel:
            continue
        extra = {"styles": styles}
        if make is pr and floor is not None:
            extra["trivial"] = floor["precision"] / 100
        named = {" ".join(r.label): curves[r.key] for r in sel}
        made += save_figure(make(named, title=f"{title} (Table I)", **extra), out / name)
    return made


def save_figure(fig, stem: Path) -> list[Path]:
    """`stem`.png and `stem`.pdf; no creation date in the PDF: the same runs, the same bytes."""
    from trip_exp.tracking import plots

    paths = []
    for ext in ("png", "pdf"):
        meta = {"CreationDate": None} if ext == "pdf" else None
        fig.savefig(stem.with_suffix(f".{ext}"), metadata=meta)
        paths.append(stem.with_suffix(f".{ext}"))
    plots.close(fig)
    return paths


def evidence_figures(verdicts, rows: list[Row], out: Path) -> list[Path]:
    """The claims' forest plot and Table I's seeds, as PNG and PDF."""
    made = save_figure(claims_forest(verdicts), out / "fig_claims")
    table1 = [r for r in rows if r.table == "I" and r.ci is not None]
    if table1:
        floor = trivial_values(table1)
        made += save_figure(seeds_figure(table1, floor and floor["f1"]), out / "fig_seeds")
    return made


def training_figures(client, rows: list[Row], out: Path) -> list[Path]:
    fig = training_figure(client, rows)
    return [] if fig is None else save_figure(fig, out / "fig_training")


def running_mean(values: list[float], window: int) -> np.ndarray:
    """The training loss per iteration is one batch's: its running mean shows the trend. A
    short run (smoke) keeps one point in four, so its curve still has points to draw."""
    window = max(1, min(window, len(values) // 4))
    return np.convolve(values, np.ones(window) / window, mode="valid")


def plot_training(ax, client, run) -> None:
    """One approach run's folds on `ax`: running-mean training loss, validation loss, the
    kept snapshot."""
    parent = f"tags.`mlflow.parentRunId` = '{run.info.run_id}' and attributes.status = 'FINISHED'"
    folds = client.search_runs([run.info.experiment_id], parent)
    folds = sorted(folds, key=lambda f: f.info.start_time)  # the order they ran in
    top = 0.0
    for colour, fold in zip(PALETTE, folds, strict=False):
        fid = fold.info.run_id
        # Stores from before the `loss/` names keep `train_loss` and `val_loss_history`.
        train = client.get_metric_history(fid, TRAIN_LOSS) or client.get_metric_history(
            fid, "train_loss"
        )
        val = client.get_metric_history(fid, VAL_LOSS) or client.get_metric_history(
            fid, "val_loss_history"
        )
        if train:
            train = sorted(train, key=lambda m: m.step)
            smooth = running_mean([m.value for m in train], 25)
            steps = [m.step for m in train][len(train) - len(smooth) :]
            ax.plot(steps, smooth, color=colour, lw=0.8, alpha=0.6)
            top = max(top, float(np.percentile(smooth, 98)))
        if val:
            steps, values = [m.step for m in val], [m.value for m in val]
            ax.plot(steps, values, color=colour, lw=1.6, label=fold.data.tags.get("fold", ""))
            best = int(np.argmin(values))
            ax.plot(steps[best], values[best], "o", color=colour, ms=5)
            top = max(top, float(np.percentile(values, 98)))
    if top > 0:  # the first iterations' spikes would flatten the rest
        ax.set_ylim(0, 1.15 * top)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # iterations


def training_figure(client, rows: list[Row]) -> Figure | None:
    """Each Table I approach's training (thin: running mean over 25 iterations) and validation
    (thick) loss per fold, from the first seed's fold runs, the folds in their runs' order and
    colours as in the runs' PR figures; the kept snapshot (lowest validation loss) as a dot."""
    shown = [r for r in rows if r.table == "I" and r.run is not None]
    if not shown:
        return None
    cols = 4
    rows_n = -(-len(shown) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(12, 2.4 * rows_n), dpi=100, squeeze=False)
    for ax, r in zip(axes.flat, shown, strict=False):
        plot_training(ax, client, (r.seeds or [r.run])[0])
        ax.set_title(" ".join(r.label), fontsize=9)
        ax.tick_params(labelsize=7)
        if not ax.lines:  # a combining approach: its nets' curves are their own rows'
            ax.axis("off")
            ax.text(
                0.5,
                0.5,
                "trains nothing:\ncombines other rows' nets",
                ha="center",
                va="center",
                fontsize=8,
                transform=ax.transAxes,
            )
    for ax in list(axes.flat)[len(shown) :]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8, frameon=False)
    fig.supxlabel("iteration", fontsize=9)
    fig.supylabel("loss", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (2.4 * rows_n)))  # the legend's strip on top
    return fig
