"""``python -m trip_exp.report [--profile NAME] [--tracking-uri URI] [--experiment NAME]
[--out FOLDER]``: Tables I and II, the paper's claims and figures from an MLflow store, side
by side with the paper, into ./reports/<experiment>/ (the DVC report stage alone writes the
committed results/, with --out results).

For every row of the paper's tables (and for runs of other approaches or settings, rows of
their own) the report takes the FINISHED approach runs of that approach, picks the grid point
with the lowest mean validation loss (the paper's selection), pools its seeds and shows the
fold-averaged metrics at the max-F1 operating point next to the paper's, with intervals over
seeds and test frames. An approach with no finished run is shown as missing. Outputs (written
to a temporary folder, then moved into place): report.html (the whole report in one page),
table1/table2 as .md, .tex and .csv, claims.md and .csv, per_seed.csv (every row's metrics
at every seed), metrics.json (for `dvc metrics show`), curves/<table>-<approach>.csv (for
`dvc plots show`), environment.json and the figures fig_pr_nonfusion, fig_pr_fusion,
fig_iou_objdet, fig_claims, fig_seeds and fig_training as .png and .pdf. It also logs them
to a `report` run in the experiment.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from trip_exp.config import PROJECT_ROOT
from trip_exp.errors import UserError
from trip_exp.scoring.metrics import METRICS, in_percent
from trip_exp.tracking import environment
from trip_exp.tracking.provenance import git_state

from . import design
from .figures import evidence_figures, figures, training_figures
from .html import render
from .logged import log_report_run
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
from .text import INTERVAL_SENTENCE, claims_csv, claims_md, not_learned, per_seed_csv, seeds_note


class ReportError(UserError, RuntimeError):
    """The store or experiment cannot be read; names which."""


def load_runs(uri: str, experiment: str):
    from trip_exp.tracking.store import client_for, missing_store

    if (path := missing_store(uri)) is not None:  # a report leaves no file behind
        raise ReportError(f"no MLflow store at {path}: run jobs first")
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


def read_curves(client, run, tmp: Path) -> dict[str, np.ndarray]:
    """A run's logged curves as fractions (the figures' and the evidence's unit)."""
    from .tables import percent_per_unit

    path = Path(client.download_artifacts(run.info.run_id, "curves.csv", str(tmp)))
    data = np.genfromtxt(path, delimiter=",", names=True)
    scale = percent_per_unit(run) / 100
    return {n: np.asarray(data[n]) * (scale if n in METRICS else 1.0) for n in data.dtype.names}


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


def add_evidence(client, rows: list[Row], tmp: Path, resamples: int | None = None):
    """Intervals on every row with per-frame statistics; the claims' verdicts, the
    tables' values (table -> `evidence.TableValues`) and each claim's power row
    (`design.power_row`). `resamples`: the frames' resamples a block (default
    `evidence.RESAMPLES`)."""
    from . import evidence

    resamples = resamples or evidence.RESAMPLES
    stats, values = add_intervals(client, rows, tmp, resamples, evidence.MC_TARGET)
    paper = {t: {r.key: r.paper for r in rows if r.table == t} for t in ("I", "II")}
    claims = evidence.load_claims()
    verdicts = evidence.evaluate_claims(claims, paper, stats, resamples, values=values)
    powers = design.power_rows(verdicts, design.test_frames(stats), evidence.CLUSTER)
    return verdicts, values, powers


def add_intervals(
    client, rows: list[Row], tmp: Path, resamples: int, mc_target: float | None = None
) -> tuple[dict, dict]:
    """Each row with per-frame statistics gets its interval, learned flag and seeds' F1;
    returns the statistics and resampled values the claims are judged on (`mc_target`: more
    resamples until the cells' ends are this precise, `evidence.table_values`)."""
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
        tv = evidence.table_values(have, resamples, mc_target=mc_target)  # shared with the claims
        values[table] = tv
        for r in rows:
            if r.table == table and r.key in have:
                r.ci = {m: evidence.cell_interval(tv.ci[r.key][m]) for m in METRICS}
                r.learned = tv.learned[r.key]
                r.seed_f1 = [p["f1"] for p in tv.per_seed[r.key]]
    return stats, values


def write_report(
    uri: str, experiment: str, out: Path, receipts: Path | None = None, resamples: int | None = None
) -> list[Row]:
    """Tables I and II, the claims and the figures from an experiment's finished runs (only
    those the receipts name, when given), written to `out` all at once: a failure leaves
    `out` as it was."""
    client, _, runs = load_runs(uri, experiment)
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
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".report-") as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "curves").mkdir()
        verdicts, values, powers = add_evidence(client, rows, tmp / "download", resamples)
        if idle := not_learned(rows):
            print(f"warning: not clearly above the trivial predictor: {', '.join(idle)}")
        (tmp / "claims.md").write_text(claims_md(verdicts))
        (tmp / "claims.csv").write_text(claims_csv(verdicts))
        (tmp / "power.md").write_text(design.markdown(powers))
        (tmp / "per_seed.csv").write_text(per_seed_csv(rows, values))
        environment.write(tmp / "environment.json", PROJECT_ROOT / environment.LOCK_FILE)
        note = seeds_note(rows)
        write_tables(tmp, rows, experiment, table_header(experiment, rows) + note)
        curves = write_curves(client, tmp, rows)
        (tmp / "metrics.json").write_text(
            json.dumps(metrics(rows, verdicts, values), indent=1) + "\n"
        )
        made = figures(curves, rows, tmp) + evidence_figures(verdicts, rows, tmp)
        made += training_figures(client, rows, tmp)
        env = json.loads((tmp / "environment.json").read_text())
        shipped = out.resolve() == PROJECT_ROOT / "results"  # its store ships as results/mlflow
        page = (experiment, uri, env, git_state(), note.replace("**", ""), shipped)
        render(tmp, rows, verdicts, powers, *page)
        for r in rows:  # the figures also go to the runs they show
            if r.run is not None and r.table == "I":
                for path in made:
                    if path.suffix == ".png":
                        client.log_artifact(r.run.info.run_id, str(path), "report")
        log_report_run(uri, experiment, verdicts, tmp, rows)
        shutil.rmtree(tmp / "download", ignore_errors=True)
        for item in tmp.iterdir():
            target = out / item.name
            if target.is_dir():
                shutil.rmtree(target)
            item.replace(target)
    return rows


def table_header(experiment: str, rows: list[Row]) -> str:
    sample = next((r.run for r in rows if r.run is not None), None)
    tags = sample.data.tags if sample else {}
    return (
        f"Experiment `{experiment}` (profile `{tags.get('profile', '?')}`, data digest "
        f"`{tags.get('data_digest', '?')[:12]}`, code "
        f"`{tags.get('mlflow.source.git.commit', '?')[:10]}`"
        f"{' dirty' if tags.get('mlflow.source.git.dirty') == 'true' else ''}). Each cell: "
        "ours ± the seeds' sd [interval] / the paper's (difference), percent; the interval: "
        f"{INTERVAL_SENTENCE}. Each seed's values: per_seed.csv. Ours is the max-F1 point of "
        "the fold-averaged curves (the folds' curves averaged at every threshold, one "
        "threshold for all folds), which is how we read the paper's 'averaged performance "
        "from cross validation'; it is not the mean of each fold's own best point. Bold is the "
        "best of ours in each column among the rows the paper reports; rows pick the grid "
        "point with the lowest mean validation loss; the last row is the "
        "everything-is-trip predictor on the same folds."
    )


def write_tables(tmp: Path, rows: list[Row], experiment: str, header: str) -> None:
    """table1/table2 as Markdown, LaTeX and CSV."""
    t1 = [r for r in rows if r.table == "I"]
    t2 = [r for r in rows if r.table == "II"]
    (tmp / "table1.md").write_text(markdown(t1, "Table I: the 11 approaches, 4-fold CV", header))
    (tmp / "table2.md").write_text(
        markdown(t2, "Table II: trained on floors 2, 4, 7, tested on the ground floor", header)
    )
    caption1 = f"The 11 approaches on {experiment}: ours (paper's, difference)."
    (tmp / "table1.tex").write_text(latex(t1, caption1, "table:overallresults"))
    caption2 = f"TripNet, HHA and RGB on the ground-floor split, {experiment}."
    (tmp / "table2.tex").write_text(latex(t2, caption2, "table:tripnet_comp"))
    (tmp / "table1.csv").write_text(csv_text(t1))
    (tmp / "table2.csv").write_text(csv_text(t2))


def write_curves(client, tmp: Path, rows: list[Row]) -> dict[str, dict]:
    """Each row's fold-averaged curves as curves/<table>-<row>.csv (DVC plots; percent, as the
    tables); Table I's returned for its figures (fractions)."""
    curves = {}
    keys = ("threshold", *METRICS)
    for r in rows:
        if r.run is None:
            continue
        c = read_curves(client, r.run, tmp / "download")
        if r.table == "I":
            curves[r.key] = c
        percent = in_percent(c)  # as the tables
        np.savetxt(
            tmp / "curves" / f"table{'1' if r.table == 'I' else '2'}-{r.key}.csv",
            np.column_stack([percent[k] for k in keys]),
            delimiter=",",
            header=",".join(keys),
            comments="",
            fmt="%.6g",
        )
    return curves


def metrics(rows: list[Row], verdicts, values: dict) -> dict:
    """metrics.json: each row's values, interval and its frame part (`values`: each table's
    `evidence.TableValues`), the trivial rows, the claims."""
    out = {f"table{'1' if r.table == 'I' else '2'}": {} for r in rows}
    for r in rows:
        if r.run is None:
            continue
        table = out[f"table{'1' if r.table == 'I' else '2'}"]
        table[r.key] = {m: round(r.ours(m), 2) for m in METRICS}
        if r.ci is not None:
            table[r.key] |= {
                f"{m}_ci95_{side}": round(r.ci[m][i], 2)
                for m in METRICS
                for i, side in enumerate(("low", "high"))
            }
            # the interval's frame part: with per_seed.csv it gives back every interval
            cell = values[r.table].ci[r.key]
            table[r.key] |= {
                f"{m}_frame_se": round(math.sqrt(cell[m].frame_var), 3) for m in METRICS
            }
            table[r.key]["frame_df"] = cell["f1"].frame_df
    for key, mark in (("table1", "I"), ("table2", "II")):
        floor = trivial_values([r for r in rows if r.table == mark])
        if floor is not None and key in out:
            out[key]["trivial"] = {m: round(v, 2) for m, v in floor.items()}
    out["claims"] = {
        v.claim["id"]: {
            "verdict": v.verdict,
            "paper": round(v.paper, 2),
            "ours": None if v.ours is None else round(v.ours, 2),
            "ci95": None if v.low is None else [round(v.low, 2), round(v.high, 2)],
            "versus": v.versus,
            "mdd": None if v.mdd is None else round(v.mdd, 2),
            "paper_excluded": v.paper_excluded,
            "seeds": v.seeds,
            "holds": v.holds,
            "p_better": None if v.p_better is None else round(v.p_better, 3),
        }
        for v in verdicts
    }
    return out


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
