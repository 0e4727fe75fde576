"""``python -m trip_exp.report [--tracking-uri URI] [--experiment NAME] [--out results/]``:
Tables I and II and the paper's figures from the MLflow store, side by side with the paper.

For every row of the paper's tables the report takes the FINISHED approach runs of that
approach, picks the grid point with the lowest mean validation loss (the paper's selection)
and shows its fold-averaged metrics at the max-F1 operating point next to the paper's, with
the difference. An approach with no finished run is shown as missing. Outputs (written to a
temporary folder, then moved into place): table1/table2 as .md, .tex and .csv, metrics.json
(for `dvc metrics show`), curves/<table>-<approach>.csv (for `dvc plots show`) and the
figures fig_pr_nonfusion, fig_pr_fusion and fig_iou_objdet as .png and .pdf.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import PROJECT_ROOT

PAPER_TABLES = Path(__file__).with_name("paper_tables.csv")
METRICS = ("precision", "recall", "f1", "trip_iou", "trip_obj_det")
HEADERS = ("Prec", "Rec", "F1", "Trip IoU", "Trip Obj Det")
FUSION_NAMES = {
    "none": "None",
    "early": "Early",
    "late_overlay": "Late Overl.",
    "mid": "Mid",
    "late_prop": "Late Prop.",
    "tripnet": "TripNet",
}
MODALITY_NAMES = {
    "none": {"d": "Depth", "hha": "HHA", "rgb": "RGB"},
    "fused": {"d": "RGB-D", "hha": "RGB-HHA"},
}


class ReportError(RuntimeError):
    """The store or experiment cannot be read; names which."""


@dataclass
class Row:
    table: str
    fusion: str  # "tripnet" for TripNet's row
    modality: str
    paper: dict[str, float]
    run: object | None = None  # the selected mlflow Run
    candidates: int = 0

    @property
    def key(self) -> str:
        return self.fusion if self.fusion == "tripnet" else f"{self.fusion}-{self.modality}"

    @property
    def label(self) -> tuple[str, str]:
        if self.fusion == "tripnet":
            return "TripNet", "RGB"
        group = "none" if self.fusion == "none" else "fused"
        return FUSION_NAMES[self.fusion], MODALITY_NAMES[group][self.modality]

    def ours(self, metric: str) -> float | None:
        if self.run is None:
            return None
        value = self.run.data.metrics.get(metric)
        return None if value is None else 100 * value


def paper_rows() -> list[Row]:
    with open(PAPER_TABLES) as f:
        return [
            Row(r["table"], r["fusion"], r["modality"], {m: float(r[m]) for m in METRICS})
            for r in csv.DictReader(f)
        ]


def matches(row: Row, tags: dict) -> bool:
    folds = "by_floor" if row.table == "I" else "ground_floor"
    if tags.get("folds") != folds:
        return False
    if row.fusion == "tripnet":
        return tags.get("model") == "tripnet"
    return (
        tags.get("model") == "fcn32s_vgg16"
        and tags.get("fusion") == row.fusion
        and tags.get("modality") == row.modality
    )


def select(rows: list[Row], runs) -> None:
    """The lowest mean validation loss among each row's runs (newest first on ties)."""
    for row in rows:
        mine = [r for r in runs if matches(row, r.data.tags)]
        row.candidates = len(mine)

        def loss(r):
            v = r.data.metrics.get("val_loss", math.inf)
            return (math.inf if math.isnan(v) else v, -r.info.start_time)

        row.run = min(mine, key=loss) if mine else None


def load_runs(uri: str, experiment: str):
    from .tracking import client_for

    client = client_for(uri)
    try:
        exp = client.get_experiment_by_name(experiment)
    except Exception as err:  # a bad URI or an unreachable server
        raise ReportError(f"cannot read the MLflow store {uri}: {err}") from None
    if exp is None:
        names = ", ".join(e.name for e in client.search_experiments()) or "none"
        raise ReportError(f"no experiment {experiment!r} in {uri} (experiments: {names})")
    runs = client.search_runs(
        [exp.experiment_id],
        "attributes.status = 'FINISHED' and tags.level = 'approach'",
        max_results=50000,
    )
    return client, exp, list(runs)


# --- tables ----------------------------------------------------------------------------------


def best_values(rows: list[Row]) -> dict[str, float]:
    best = {}
    for m in METRICS:
        values = [r.ours(m) for r in rows if r.ours(m) is not None]
        best[m] = max(values) if values else math.nan
    return best


def cell_md(row: Row, m: str, best: dict) -> str:
    ours = row.ours(m)
    if ours is None:
        return f"missing / {row.paper[m]:.1f}"
    text = f"{ours:.1f}"
    if round(ours, 1) == round(best[m], 1):
        text = f"**{text}**"
    return f"{text} / {row.paper[m]:.1f} ({ours - row.paper[m]:+.1f})"


def trivial_values(rows: list[Row]) -> dict[str, float] | None:
    """The everything-is-trip predictor on the table's test floors (percent), as the runs
    logged it: the same folds for every row, so any selected run's values serve."""
    for r in rows:
        if r.run is not None and all(f"trivial_{m}" in r.run.data.metrics for m in METRICS):
            return {m: 100 * r.run.data.metrics[f"trivial_{m}"] for m in METRICS}
    return None


TRIVIAL_LABEL = ("Trivial", "everything trip")


def markdown(rows: list[Row], title: str, header: str) -> str:
    best = best_values(rows)
    lines = [f"### {title}", "", header, ""]
    lines.append("| Fusion | Modality | " + " | ".join(HEADERS) + " | MLflow run |")
    lines.append("|---|---|" + "---:|" * len(HEADERS) + "---|")
    for r in rows:
        fusion, modality = r.label
        run = f"`{r.run.info.run_name}` {r.run.info.run_id[:8]}" if r.run else "no finished run"
        cells = " | ".join(cell_md(r, m, best) for m in METRICS)
        lines.append(f"| {fusion} | {modality} | {cells} | {run} |")
    floor = trivial_values(rows)
    if floor is not None:
        cells = " | ".join(f"{floor[m]:.1f}" for m in METRICS)
        lines.append(f"| {TRIVIAL_LABEL[0]} | {TRIVIAL_LABEL[1]} | {cells} | baseline |")
    return "\n".join(lines) + "\n"


def cell_tex(row: Row, m: str, best: dict) -> str:
    ours = row.ours(m)
    paper = f"{row.paper[m]:.1f}"
    if ours is None:
        return f"-- {{\\scriptsize({paper})}}"
    text = f"{ours:.1f}"
    if round(ours, 1) == round(best[m], 1):
        text = f"\\textbf{{{text}}}"
    diff = ours - row.paper[m]
    sign = "+" if diff >= 0 else "$-$"
    return f"{text} {{\\scriptsize({paper}, {sign}{abs(diff):.1f})}}"


def latex(rows: list[Row], caption: str, label: str) -> str:
    best = best_values(rows)
    out = [
        "% Generated by python -m trip_exp.report: ours (paper's, difference), percent.",
        "\\begin{table}[t]",
        "\\centering",
        f"\\caption{{{caption}}}",
        "\\begin{tabular}{@{}llccccc@{}}",
        "\\toprule",
        "Fusion & Modality & Prec & Rec & F1 & Trip IoU & Trip Obj Det. \\\\",
        "\\midrule",
    ]
    previous = None
    for r in rows:
        fusion, modality = r.label
        if previous is not None and fusion != previous:
            out.append("\\midrule")
        shown = fusion if fusion != previous else ""
        cells = " & ".join(cell_tex(r, m, best) for m in METRICS)
        out.append(f"{shown} & {modality} & {cells} \\\\")
        previous = fusion
    floor = trivial_values(rows)
    if floor is not None:
        cells = " & ".join(f"{floor[m]:.1f}" for m in METRICS)
        out += ["\\midrule", f"{TRIVIAL_LABEL[0]} & {TRIVIAL_LABEL[1]} & {cells} \\\\"]
    out += ["\\bottomrule", "\\end{tabular}", f"\\label{{{label}}}", "\\end{table}", ""]
    return "\n".join(out)


def csv_text(rows: list[Row]) -> str:
    head = ["table", "fusion", "modality"]
    head += [f"{kind}_{m}" for m in METRICS for kind in ("ours", "paper", "diff")]
    head += ["val_loss", "threshold", "grid_points", "run_id", "run_name"]
    lines = [",".join(head)]
    for r in rows:
        vals = [r.table, r.fusion, r.modality]
        for m in METRICS:
            ours = r.ours(m)
            vals += [
                "" if ours is None else f"{ours:.2f}",
                f"{r.paper[m]:.1f}",
                "" if ours is None else f"{ours - r.paper[m]:+.2f}",
            ]
        metrics = r.run.data.metrics if r.run else {}
        vals += [
            f"{metrics['val_loss']:.6g}" if "val_loss" in metrics else "",
            f"{metrics['threshold']:.3f}" if "threshold" in metrics else "",
            str(r.candidates),
            r.run.info.run_id if r.run else "",
            r.run.info.run_name if r.run else "",
        ]
        lines.append(",".join(vals))
    floor = trivial_values(rows)
    if floor is not None:
        vals = [rows[0].table, "trivial", "all_trip"]
        for m in METRICS:
            vals += [f"{floor[m]:.2f}", "", ""]
        lines.append(",".join(vals + ["", "", "", "", ""]))
    return "\n".join(lines) + "\n"


# --- curves and figures ------------------------------------------------------------------------


def read_curves(client, run_id: str, tmp: Path) -> dict[str, np.ndarray]:
    path = Path(client.download_artifacts(run_id, "curves.csv", str(tmp)))
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(data[name]) for name in data.dtype.names}


def figures(curves: dict[str, dict], rows: list[Row], out: Path) -> list[Path]:
    from . import plots

    table1 = [r for r in rows if r.table == "I" and r.key in curves]

    def named(sel):
        return {" ".join(r.label): curves[r.key] for r in sel}

    made = []
    specs = [
        (
            "fig_pr_nonfusion",
            plots.precision_recall,
            [r for r in table1 if r.fusion == "none"],
            "Precision-recall, no fusion (Table I)",
        ),
        (
            "fig_pr_fusion",
            plots.precision_recall,
            [r for r in table1 if r.fusion != "none"],
            "Precision-recall, fusion (Table I)",
        ),
        (
            "fig_iou_objdet",
            plots.iou_vs_detection,
            [r for r in table1 if r.fusion != "none"],
            "Trip IoU vs trip object detection, fusion (Table I)",
        ),
    ]
    floor = trivial_values([r for r in rows if r.table == "I"])
    for name, make, sel, title in specs:
        if not sel:
            continue
        extra = {}
        if make is plots.precision_recall and floor is not None:
            extra["trivial"] = floor["precision"] / 100
        fig = make(named(sel), title=title, **extra)
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}")
            made.append(out / f"{name}.{ext}")
        plots.close(fig)
    return made


def receipt_runs(folder: Path) -> set[str]:
    """Run ids named by the DVC stages' receipts (results/runs/*.json)."""
    files = sorted(Path(folder).glob("*.json"))
    if not files:
        raise ReportError(f"no receipts (*.json) in {folder}")
    ids: set[str] = set()
    for f in files:
        try:
            ids.update(json.loads(f.read_text())["runs"])
        except (ValueError, KeyError) as err:
            raise ReportError(f"receipt {f} is not readable: {err}") from None
    return ids


def write_report(uri: str, experiment: str, out: Path, receipts: Path | None = None) -> list[Row]:
    client, exp, runs = load_runs(uri, experiment)
    if receipts is not None:  # only the runs the current pipeline made or reused
        wanted = receipt_runs(receipts)
        runs = [r for r in runs if r.info.run_id in wanted]
    rows = paper_rows()
    select(rows, runs)
    sample = next((r.run for r in rows if r.run is not None), None)
    tags = sample.data.tags if sample else {}
    header = (
        f"Experiment `{experiment}` (profile `{tags.get('profile', '?')}`, data digest "
        f"`{tags.get('data_digest', '?')[:12]}`, code `{tags.get('git_commit', '?')[:10]}`"
        f"{' dirty' if tags.get('git_dirty') == 'true' else ''}). Each cell: ours / the "
        "paper's (difference), percent, at the max-F1 operating point; bold is the best of "
        "ours in each column. Rows pick the grid point with the lowest mean validation loss."
    )
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".report-") as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "curves").mkdir()
        t1 = [r for r in rows if r.table == "I"]
        t2 = [r for r in rows if r.table == "II"]
        (tmp / "table1.md").write_text(
            markdown(t1, "Table I: the 11 approaches, 4-fold CV", header)
        )
        (tmp / "table2.md").write_text(
            markdown(t2, "Table II: trained on floors 2, 4, 7, tested on the ground floor", header)
        )
        (tmp / "table1.tex").write_text(
            latex(
                t1,
                f"The 11 approaches on {experiment}: ours (paper's, difference).",
                "table:overallresults",
            )
        )
        (tmp / "table2.tex").write_text(
            latex(
                t2,
                f"TripNet, HHA and RGB on the ground-floor split, {experiment}.",
                "table:tripnet_comp",
            )
        )
        (tmp / "table1.csv").write_text(csv_text(t1))
        (tmp / "table2.csv").write_text(csv_text(t2))
        metrics = {f"table{'1' if r.table == 'I' else '2'}": {} for r in rows}
        curves = {}
        for r in rows:
            if r.run is None:
                continue
            table = "table1" if r.table == "I" else "table2"
            metrics[table][r.key] = {m: round(r.ours(m), 2) for m in METRICS}
            c = read_curves(client, r.run.info.run_id, tmp / "download")
            if r.table == "I":
                curves[r.key] = c
            keys = ("threshold", *METRICS)
            np.savetxt(
                tmp / "curves" / f"{table}-{r.key}.csv",
                np.column_stack([c[k] for k in keys]),
                delimiter=",",
                header=",".join(keys),
                comments="",
                fmt="%.6g",
            )
        for key, table in (("table1", t1), ("table2", t2)):
            floor = trivial_values(table)
            if floor is not None:
                metrics[key]["trivial"] = {m: round(v, 2) for m, v in floor.items()}
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
        made = figures(curves, rows, tmp)
        for r in rows:  # the figures also go to the runs they show
            if r.run is not None and r.table == "I":
                for path in made:
                    if path.suffix == ".png":
                        client.log_artifact(r.run.info.run_id, str(path), "report")
        shutil.rmtree(tmp / "download", ignore_errors=True)
        for item in tmp.iterdir():
            target = out / item.name
            if target.is_dir():
                shutil.rmtree(target)
            item.replace(target)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow store (default: $MLFLOW_TRACKING_URI, else ./mlflow.db)",
    )
    parser.add_argument("--experiment", default="trip_exp-cpu-synthetic")
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "results")
    parser.add_argument(
        "--receipts",
        type=Path,
        default=None,
        help="only the runs named in these DVC receipts (results/runs)",
    )
    args = parser.parse_args(argv)
    from .tracking import default_uri

    uri = args.tracking_uri or default_uri()
    try:
        rows = write_report(uri, args.experiment, args.out, args.receipts)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    found = sum(r.run is not None for r in rows)
    print(f"{found}/{len(rows)} rows have a finished run; tables and figures in {args.out}")
    print((args.out / "table1.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
