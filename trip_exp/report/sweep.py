"""The end of a sweep, printed under its job counts: the approaches it ran side by side (F1 as
the seed mean with a 95 % interval over seeds and test frames, and the everything-is-trip
row), the runs it added beyond its own jobs (a late overlay's single-modality nets), and
where to see them in the MLflow UI."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from .build import add_intervals, load_runs
from .tables import extra_rows, select, trivial_values

RESAMPLES = 200  # a quick look; the report's ends are exact to 0.05 point (10 000 and up)


def summary(uri: str, experiment: str, job_runs: list[str], started_ms: int) -> list[str]:
    from trip_exp.tracking.store import browse_lines

    client, exp, runs = load_runs(uri, experiment)
    jobs = set(job_runs)
    added = [r for r in runs if r.info.run_id not in jobs and r.info.start_time >= started_ms]
    shown = [r for r in runs if r.info.run_id in jobs] + added
    if not shown:
        return browse_lines(uri, exp.experiment_id)
    rows = extra_rows([], shown)  # one row per approach and setting, its seeds pooled
    select(rows, shown)
    with tempfile.TemporaryDirectory(prefix="trip_exp-sweep-") as tmp:
        add_intervals(client, rows, Path(tmp), RESAMPLES)
    # as wide as the longest label: a variant row names its settings
    w = max([30, *(len(" ".join(r.label)) for r in rows)]) + 2
    head = f"F1 % [95 % interval, quick: {RESAMPLES} resamples]"
    lines = [f"{'approach':<{w}}{'table':>6}{'seeds':>6}  {head}"]
    for table in ("I", "II"):
        mine = [r for r in rows if r.table == table]
        for r in mine:
            f1 = r.ours("f1")
            ci = f" [{r.ci['f1'][0]:.1f}, {r.ci['f1'][1]:.1f}]" if r.ci else ""
            text = "" if f1 is None else f"{f1:.1f}{ci}"
            lines.append(f"{' '.join(r.label):<{w}}{table:>6}{len(r.seeds):>6}  {text}")
        floor = trivial_values(mine)
        if floor is not None and not math.isnan(floor["f1"]):
            lines.append(
                f"{'everything-is-trip predictor':<{w}}{table:>6}{'':>6}  {floor['f1']:.1f}"
            )
    if added:
        names = ", ".join(f"{r.info.run_name} ({r.info.run_id[:8]})" for r in added)
        lines.append(f"added by the sweep: {names}")
    return lines + browse_lines(uri, exp.experiment_id)
