"""The report run in MLflow: the verdicts, each row's pooled runs and intervals, the tables as
MLflow tables and the figures, through the `Tracker` like every other run."""

from __future__ import annotations

import time
from pathlib import Path

from trip_exp.scoring.metrics import METRICS, UNIT_TAG

from .tables import Row, percent_per_unit
from .text import seed_counts


def log_report_run(uri: str, experiment: str, verdicts, tmp: Path, rows: list[Row]) -> None:
    """The claims' verdicts and each approach's intervals in MLflow: the intervals on the
    approach runs, the rest on a report run that ends FINISHED, or FAILED / KILLED with the
    reason like any other run."""

    from trip_exp.tracking.provenance import git_state
    from trip_exp.tracking.runs import Tracker

    tracker = Tracker(uri, experiment)
    client = tracker.client
    log_intervals(client, rows)
    note = (
        "Tables I and II of McMahon et al. (RA-L 2017) rebuilt from this experiment's runs: "
        "`table1.json` / `table2.json` (ours, our 95 % interval, the paper's), the figures "
        "comparing the approaches (`fig_*.png`) and the paper's claims with their verdicts."
    )
    git = git_state()
    tags = {
        "level": "report",
        UNIT_TAG: "percent",
        "mlflow.note.content": note,
        "mlflow.source.name": "python -m trip_exp.report",
        "mlflow.source.git.commit": git["commit"],
        "mlflow.source.git.dirty": git["dirty"],
    }
    with tracker.run("report", tags) as rid:
        _log_report(client, rid, verdicts, tmp, rows)


def log_intervals(client, rows: list[Row]) -> None:
    """Each row's 95 % intervals onto its approach run (`ci95_low.f1`, ...), in the run's unit;
    a report of the same runs again adds no history."""
    from mlflow.entities import Metric

    for r in rows:
        if r.run is None or r.ci is None:
            continue
        now = int(time.time() * 1000)
        ms = [
            Metric(f"ci95_{side}.{m}", r.ci[m][i] / percent_per_unit(r.run), now, 0)
            for m in METRICS
            for i, side in enumerate(("low", "high"))
        ]
        if any(r.run.data.metrics.get(m.key) != m.value for m in ms):
            client.log_batch(r.run.info.run_id, metrics=ms)


def _log_report(client, rid: str, verdicts, tmp: Path, rows: list[Row]) -> None:
    client.log_param(rid, "seeds", seed_counts(rows))
    for r in rows:  # the runs pooled into each row, its seeds'
        if r.seeds:
            client.set_tag(rid, f"runs.{key_of(r)}", ",".join(x.info.run_id for x in r.seeds))
    for v in verdicts:
        client.set_tag(rid, f"claim.{v.claim['id']}", v.verdict)
        if v.seeds:
            client.set_tag(rid, f"claim.{v.claim['id']}.holds", f"{v.holds} of {v.seeds}")
        if v.p_better is not None:
            client.log_metric(rid, f"claim.{v.claim['id']}.p_better", v.p_better)
    client.log_artifact(rid, str(tmp / "claims.md"))
    if (tmp / "report.html").is_file():
        client.log_artifact(rid, str(tmp / "report.html"))  # the whole report, one file
    client.log_artifact(rid, str(tmp / "environment.json"))  # what made these numbers
    client.log_artifact(rid, str(tmp / "claims.csv"))
    for name in ("table1.md", "table2.md", "metrics.json"):
        client.log_artifact(rid, str(tmp / name))
    for table, name in (("I", "table1.json"), ("II", "table2.json")):
        mine = [r for r in rows if r.table == table]
        client.log_table(rid, data=table_columns(mine), artifact_file=name)
    for fig in sorted(tmp.glob("fig_*.png")):
        client.log_artifact(rid, str(fig))
    # The headline numbers, findable in the runs table: each row's F1 (seed mean, percent
    # like every run's metrics).
    headline = {f"f1.{key_of(r)}": r.ours("f1") for r in rows if r.ours("f1") is not None}
    headline |= {f"f1_sd.{key_of(r)}": r.spread("f1") for r in rows if r.spread("f1") is not None}
    for key, value in headline.items():
        client.log_metric(rid, key, value)


def key_of(row: Row) -> str:
    """The row's name in MLflow keys, which allow no "@": `none-hha:ground_floor`."""
    return row.name.replace("@", ":")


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
