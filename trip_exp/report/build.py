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
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trip_exp.config import PROJECT_ROOT
from trip_exp.errors import UserError
from trip_exp.scoring.metrics import METRICS
from trip_exp.tracking import environment

from .evidence import LEARNED_RATIO
from .tables import (
    Row,
    csv_text,
    extra_rows,
    latex,
    markdown,
    paper_rows,
    select,
    trivial_values,
)


class ReportError(UserError, RuntimeError):
    """The store or experiment cannot be read; names which."""


def load_runs(uri: str, experiment: str):
    from trip_exp.tracking.store import client_for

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


# --- curves and figures ------------------------------------------------------------------------


def read_curves(client, run_id: str, tmp: Path) -> dict[str, np.ndarray]:
    path = Path(client.download_artifacts(run_id, "curves.csv", str(tmp)))
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(data[name]) for name in data.dtype.names}


def figures(curves: dict[str, dict], rows: list[Row], out: Path) -> list[Path]:
    from trip_exp.scoring import plots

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
        made += save_figure(make(named(sel), title=title, **extra), out / name)
    return made


def save_figure(fig, stem: Path) -> list[Path]:
    """`stem`.png and `stem`.pdf; no creation date in the PDF: the same runs, the same bytes."""
    from trip_exp.scoring import plots

    paths = []
    for ext in ("png", "pdf"):
        meta = {"CreationDate": None} if ext == "pdf" else None
        fig.savefig(stem.with_suffix(f".{ext}"), metadata=meta)
        paths.append(stem.with_suffix(f".{ext}"))
    plots.close(fig)
    return paths


def evidence_figures(verdicts, rows: list[Row], out: Path) -> list[Path]:
    """The claims' forest plot and Table I's seeds, as PNG and PDF."""
    from .figures import claims_forest, seeds_figure

    made = save_figure(claims_forest(verdicts), out / "fig_claims")
    table1 = [r for r in rows if r.table == "I" and r.ci is not None]
    if table1:
        floor = trivial_values(table1)
        made += save_figure(seeds_figure(table1, floor and floor["f1"]), out / "fig_seeds")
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


def load_folds(client, run, tmp: Path):
    """The per-frame statistics of an approach run's folds, or None when a fold run has
    none (runs from before they were logged)."""
    from .evidence import Folds

    children = client.search_runs(
        [run.info.experiment_id],
        f"tags.`mlflow.parentRunId` = '{run.info.run_id}' and attributes.status = 'FINISHED'",
        max_results=1000,
    )
    folds = {}
    for child in children:
        try:
            path = client.download_artifacts(child.info.run_id, "frame_stats.npz", str(tmp))
        except Exception:  # MLflow raises several kinds for a missing artifact
            return None
        with np.load(path) as f:
            folds[child.data.tags["fold"]] = {k: f[k] for k in f.files}
    return Folds(folds) if folds else None


def add_evidence(client, rows: list[Row], tmp: Path, resamples: int):
    """Intervals on every row with per-frame statistics; the claims' verdicts."""
    from . import evidence

    stats: dict[str, dict] = {"I": {}, "II": {}}
    for r in rows:
        seeds = [load_folds(client, run, tmp / r.key / run.info.run_id) for run in r.seeds]
        if seeds and all(f is not None for f in seeds):
            stats[r.table][r.key] = seeds
    values = {}
    for table, have in stats.items():
        if not have:
            continue
        values[table] = tv = evidence.table_values(have, resamples)  # shared with the claims
        for r in rows:
            if r.table == table and r.key in have:
                r.ci = {m: evidence.interval(tv.resampled[r.key][m]) for m in METRICS}
                r.learned = tv.learned[r.key]
                r.seed_f1 = [p["f1"] for p in tv.per_seed[r.key]]
    paper = {t: {r.key: r.paper for r in rows if r.table == t} for t in ("I", "II")}
    return evidence.evaluate_claims(evidence.load_claims(), paper, stats, resamples, values=values)


def seed_counts(rows: list[Row]) -> str:
    """The seeds per approach among the rows that ran: "3", or "1-3" when they differ."""
    counts = sorted({len(r.seeds) for r in rows if r.run is not None})
    return str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"


def not_learned(rows: list[Row]) -> list[str]:
    return [" ".join(r.label) for r in rows if r.learned is False]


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
            f" **Not clearly above the trivial predictor (F1 under {LEARNED_RATIO:g}x its F1): "
            f"{', '.join(idle)}: these nets did not learn, and no claim is judged on them.**"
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
        "the everything-is-trip predictor's). `approx` claims must also contain the paper's "
        "value; `wins` counts the metrics whose interval is above 0.",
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
                paper += f" (claimed ~{c['value']:+.1f})"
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


def log_report_run(client, exp, verdicts, tmp: Path, rows: list[Row]) -> None:
    """The claims' verdicts and each approach's intervals in MLflow."""
    from mlflow.entities import Metric

    for r in rows:
        if r.run is not None and r.ci is not None:
            now = int(time.time() * 1000)
            ms = [
                Metric(f"ci95_{side}.{m}", r.ci[m][i] / 100, now, 0)
                for m in METRICS
                for i, side in enumerate(("low", "high"))
            ]
            client.log_batch(r.run.info.run_id, metrics=ms)
    note = (
        "Tables I and II of McMahon et al. (RA-L 2017) rebuilt from this experiment's runs: "
        "`table1.json` / `table2.json` (ours, our 95 % interval, the paper's), the figures "
        "comparing the approaches (`fig_*.png`) and the paper's claims with their verdicts."
    )
    tags = {"level": "report", "mlflow.note.content": note, "mlflow.source.name": "report"}
    run = client.create_run(exp.experiment_id, tags=tags, run_name="report")
    rid = run.info.run_id
    client.log_param(rid, "seeds", seed_counts(rows))
    for r in rows:  # the runs pooled into each row, its seeds'
        if r.seeds:
            client.set_tag(rid, f"runs.{r.key}", ",".join(x.info.run_id for x in r.seeds))
    for v in verdicts:
        client.set_tag(rid, f"claim.{v.claim['id']}", v.verdict)
        if v.seeds:
            client.set_tag(rid, f"claim.{v.claim['id']}.holds", f"{v.holds} of {v.seeds}")
        if v.p_better is not None:
            client.log_metric(rid, f"claim.{v.claim['id']}.p_better", v.p_better)
    client.log_artifact(rid, str(tmp / "claims.md"))
    client.log_artifact(rid, str(tmp / "environment.json"))  # what made these numbers
    client.log_artifact(rid, str(tmp / "claims.csv"))
    for name in ("table1.md", "table2.md", "metrics.json"):
        client.log_artifact(rid, str(tmp / name))
    for table, name in (("I", "table1.json"), ("II", "table2.json")):
        mine = [r for r in rows if r.table == table]
        client.log_table(rid, data=table_columns(mine), artifact_file=name)
    for fig in sorted(tmp.glob("fig_*.png")):
        client.log_artifact(rid, str(fig))
    client.set_terminated(rid, "FINISHED")


def table_columns(rows: list[Row]) -> dict[str, list]:
    """A table's rows as MLflow table columns: approach, then per metric ours, our 95 %
    interval and the paper's (percent; empty where an approach has no finished run)."""
    columns: dict[str, list] = {"approach": [" ".join(r.label) for r in rows]}
    for m in METRICS:
        columns[f"{m}_ours"] = [r.ours(m) for r in rows]
        columns[f"{m}_ci95_low"] = [r.ci[m][0] if r.ci else None for r in rows]
        columns[f"{m}_ci95_high"] = [r.ci[m][1] if r.ci else None for r in rows]
        columns[f"{m}_paper"] = [r.paper[m] if r.has_paper() else None for r in rows]
    columns["run_id"] = [r.run.info.run_id if r.run else "" for r in rows]
    return columns


def write_report(
    uri: str, experiment: str, out: Path, receipts: Path | None = None, resamples: int = 1000
) -> list[Row]:
    client, exp, runs = load_runs(uri, experiment)
    if receipts is not None:  # only the runs the current pipeline made or reused
        wanted = receipt_runs(receipts)
        runs = [r for r in runs if r.info.run_id in wanted]
    rows = paper_rows()
    rows += extra_rows(rows, runs)  # runs of other approaches or settings: rows of their own
    rows.sort(key=lambda r: r.table)  # stable: each table's paper rows, then its extra ones
    select(rows, runs)
    if not any(r.run is not None for r in rows):
        raise ReportError(
            f"no row of Tables I and II has a finished run in experiment {experiment!r}"
            + (f" among the receipts in {receipts}" if receipts is not None else "")
            + "; nothing written"
        )
    sample = next((r.run for r in rows if r.run is not None), None)
    tags = sample.data.tags if sample else {}
    header = (
        f"Experiment `{experiment}` (profile `{tags.get('profile', '?')}`, data digest "
        f"`{tags.get('data_digest', '?')[:12]}`, code "
        f"`{tags.get('mlflow.source.git.commit', '?')[:10]}`"
        f"{' dirty' if tags.get('mlflow.source.git.dirty') == 'true' else ''}). Each cell: "
        "ours [95 % bootstrap interval over the test frames, resampled within each fold] / the "
        "paper's (difference), percent. Ours is the max-F1 point of the fold-averaged curves (the "
        "folds' curves averaged at every threshold, one threshold for all folds), which is "
        "how we read the paper's 'averaged performance from cross validation'; it is not the "
        "mean of each fold's own best point. Bold is the best of ours in each column; rows "
        "pick the grid point with the lowest mean validation loss; the last row is the "
        "everything-is-trip predictor on the same folds."
    )
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".report-") as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "curves").mkdir()
        verdicts = add_evidence(client, rows, tmp / "download", resamples)
        header += seeds_note(rows)
        if idle := not_learned(rows):
            print(f"warning: not clearly above the trivial predictor: {', '.join(idle)}")
        (tmp / "claims.md").write_text(claims_md(verdicts))
        environment.write(tmp / "environment.json", PROJECT_ROOT / environment.LOCK_FILE)
        (tmp / "claims.csv").write_text(claims_csv(verdicts))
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
            if r.ci is not None:
                metrics[table][r.key] |= {
                    f"{m}_ci95_{side}": round(r.ci[m][i], 2)
                    for m in METRICS
                    for i, side in enumerate(("low", "high"))
                }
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
        metrics["claims"] = {
            v.claim["id"]: {
                "verdict": v.verdict,
                "paper": round(v.paper, 2),
                "ours": None if v.ours is None else round(v.ours, 2),
                "ci95": None if v.low is None else [round(v.low, 2), round(v.high, 2)],
                "seeds": v.seeds,
                "holds": v.holds,
                "p_better": None if v.p_better is None else round(v.p_better, 3),
            }
            for v in verdicts
        }
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
        made = figures(curves, rows, tmp) + evidence_figures(verdicts, rows, tmp)
        for r in rows:  # the figures also go to the runs they show
            if r.run is not None and r.table == "I":
                for path in made:
                    if path.suffix == ".png":
                        client.log_artifact(r.run.info.run_id, str(path), "report")
        log_report_run(client, exp, verdicts, tmp, rows)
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
    parser.add_argument(
        "--profile", default="cpu", help="the profile whose runs to report (default: cpu)"
    )
    parser.add_argument("--data", default="synthetic", help="the data set (default: synthetic)")
    parser.add_argument(
        "--experiment",
        default=None,
        help="MLflow experiment (default: trip_exp-<profile>-<data>, what `python -m trip_exp` "
        "logs to; dvc repro logs to dvc-<profile>)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the folder to write (default: ./reports/<experiment>; the committed results/ "
        "only the DVC report stage writes, with --out results)",
    )
    parser.add_argument(
        "--receipts",
        type=Path,
        default=None,
        help="only the runs named in these DVC receipts (results/runs)",
    )
    args = parser.parse_args(argv)
    from trip_exp.tracking.store import default_uri

    uri = args.tracking_uri or default_uri()
    try:
        experiment = args.experiment or f"trip_exp-{args.profile}-{args.data}"
        args.out = args.out or Path("reports") / experiment
        rows = write_report(uri, experiment, args.out, args.receipts)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    found = sum(r.run is not None for r in rows)
    print(f"{found}/{len(rows)} rows have a finished run; tables and figures in {args.out}")
    print((args.out / "table1.md").read_text())
    return 0
