"""``python -m trip_exp.tools.timeline``: where a `dvc repro` spent its time, from its runs' own
start and end times: per stage (the pretraining experiment's runs as the pretrain stage,
each experiment stage's by its receipt in `results/runs/`) its span, its jobs' summed run
time, and the core time left idle in the span (span x cores - each run's time x the cores its
threads hold), then the gaps between stages (rendering, stage starts, the report).

    python -m trip_exp.tools.timeline --tracking-uri sqlite:////abs/mlflow.db [--cores 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from trip_exp.config import PROJECT_ROOT

RECEIPTS = PROJECT_ROOT / "results" / "runs"
PRETRAIN_EXPERIMENT = "dvc-pretrain-cpu"


def spans(client, run_ids) -> list[tuple[float, float, int]]:
    """(start, end) in seconds and torch threads of each run of this store that has ended (a
    receipt of another store's runs, one not yet rewritten, gives none)."""
    from mlflow.exceptions import MlflowException

    out = []
    for run_id in run_ids:
        try:
            run = client.get_run(run_id)
        except MlflowException:
            continue
        params = run.data.params  # a job's config, a pretrained net's runtime record
        threads = int(params.get("train.threads") or params.get("runtime.threads") or 0)
        if run.info.end_time:
            out.append((run.info.start_time / 1000, run.info.end_time / 1000, threads or 1))
    return out


def stage_row(name: str, runs: list[tuple[float, float, int]], cores: int) -> dict:
    """A stage's span, run time and idle core time (a run holds min(threads, cores) cores)."""
    start, end = min(r[0] for r in runs), max(r[1] for r in runs)
    busy = sum(e - s for s, e, _ in runs)
    held = sum((e - s) * min(t, cores) for s, e, t in runs)
    return {"stage": name, "start": start, "end": end, "span": end - start, "jobs": len(runs),
            "run_time": busy, "idle": max(0.0, (end - start) * cores - held)}  # fmt: skip


def stages(client, receipts: Path, pretrain_experiment: str, cores: int) -> list[dict]:
    rows = []
    pretrain = client.get_experiment_by_name(pretrain_experiment)
    if pretrain is not None:  # every pretrained net is one multirun: one stage
        found = client.search_runs([pretrain.experiment_id], "attributes.status = 'FINISHED'")
        if runs := spans(client, [r.info.run_id for r in found]):
            rows.append(stage_row("pretrain", runs, cores))
    for receipt in sorted(receipts.glob("*.json")):
        jobs = json.loads(receipt.read_text()).get("jobs", [])
        if runs := spans(client, [j["run_id"] for j in jobs if j.get("run_id")]):
            rows.append(stage_row(receipt.stem, runs, cores))
    return sorted(rows, key=lambda r: r["start"])


def minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f}"


def table(rows: list[dict], cores: int) -> str:
    lines = [
        f"| stage | span (min) | jobs | run time (min) | idle core time (min, {cores} cores) "
        "| gap before (min) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    last = None
    for r in rows:
        gap = "" if last is None else minutes(max(0.0, r["start"] - last))
        lines.append(
            f"| {r['stage']} | {minutes(r['span'])} | {r['jobs']} | {minutes(r['run_time'])} "
            f"| {minutes(r['idle'])} | {gap} |"
        )
        last = r["end"]
    first, end = rows[0]["start"], rows[-1]["end"]
    idle = sum(r["idle"] for r in rows)
    gaps = (end - first) - sum(r["span"] for r in rows)
    lines.append(
        f"\nfirst run to last: {minutes(end - first)} min; idle core time inside stages "
        f"{minutes(idle)} min; between stages {minutes(gaps)} min of wall time"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.tools.timeline",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--tracking-uri", required=True, help="the store the pipeline ran into")
    parser.add_argument("--receipts", type=Path, default=RECEIPTS)
    parser.add_argument("--pretrain-experiment", default=PRETRAIN_EXPERIMENT)
    parser.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    from trip_exp.tracking.store import client_for, missing_store

    if (db := missing_store(args.tracking_uri)) is not None:
        print(f"error: {db}: no such MLflow store", file=sys.stderr)  # and none made here
        return 2

    client = client_for(args.tracking_uri)
    rows = stages(client, args.receipts, args.pretrain_experiment, args.cores)
    if not rows:
        print(f"error: no finished runs of the pipeline in {args.tracking_uri}", file=sys.stderr)
        return 2
    print(table(rows, args.cores))
    return 0


if __name__ == "__main__":
    sys.exit(main())
