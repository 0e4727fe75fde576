"""results/report.html: one self-contained page a reviewer can read offline. The verdicts
first, then Tables I and II with their intervals and seed spread, the paper's figures, F1 per
test floor, the training curves, the protocol against the paper's, and the provenance of
every number. Figures are inline PNGs, nothing is fetched, and the same runs give the same
bytes (no clock in it)."""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path

import numpy as np

from trip_exp.config import PROJECT_ROOT
from trip_exp.scoring.metrics import METRICS

from .design import HEADER as POWER_HEADER
from .design import cells as power_cells_of
from .protocol import protocol
from .tables import HEADERS, Row, best_values, logged, sd_text, trivial_values
from .text import INTERVAL_SENTENCE, claim_cells, claims_intro, comparison, seed_counts

TEMPLATE = Path(__file__).with_name("report.html.j2")
FIGURES = {
    "claims": "fig_claims.png",
    "seeds": "fig_seeds.png",
    "pr_nonfusion": "fig_pr_nonfusion.png",
    "pr_fusion": "fig_pr_fusion.png",
    "iou_objdet": "fig_iou_objdet.png",
    "training": "fig_training.png",
}
TIMING_RECORD = PROJECT_ROOT / "docs" / "timing.json"  # written by trip_exp.tools.timing


def pooled_runs(rows: list[Row]) -> list:
    """Every run the rows pool: each row's seeds (its one run without seeds)."""
    return [x for r in rows for x in (r.seeds or ([r.run] if r.run else []))]


def data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def cell(row: Row, m: str, best: dict) -> dict:
    ours = row.ours(m)
    return {
        "ours": None if ours is None else f"{ours:.1f}",
        # bold means what it means in table1.md: the best of ours in the column (paper's rows)
        "best": ours is not None and row.reported and round(ours, 1) == round(best[m], 1),
        "sd": None if row.spread(m) is None else sd_text(row.spread(m)),
        "ci": None if row.ci is None else f"[{row.ci[m][0]:.1f}, {row.ci[m][1]:.1f}]",
        "paper": f"{row.paper[m]:.1f}" if row.has_paper() else "–",
        "diff": f"{ours - row.paper[m]:+.1f}" if ours is not None and row.has_paper() else "",
    }


def table(rows: list[Row]) -> dict:
    floor, best = trivial_values(rows), best_values(rows)
    return {
        "headers": HEADERS,
        "rows": [
            {"label": r.label, "cells": [cell(r, m, best) for m in METRICS], "run": r.run}
            for r in rows
        ],
        "trivial": None if floor is None else [f"{floor[m]:.1f}" for m in METRICS],
    }


def verdict_rows(verdicts) -> list[dict]:
    """The claims as the page shows them: the same cells as claims.md (`text.claim_cells`)."""
    out = []
    for v in verdicts:
        t = claim_cells(v)
        if v.claim["kind"] == "approx" and t["note"]:
            t["note"] += ": supported only if the 90 % interval lies in it"
        out.append(
            t
            | {
                "words": v.claim["words"],
                "comparison": comparison(v.claim),
                "verdict": v.verdict,
                "detail": v.detail if v.verdict == "withheld" else "",
            }
        )
    return out


def power_cells(row: dict, words: dict[str, str]) -> dict:
    """One claim's power row as the page shows it: its cells, the claim named by its words
    as in the verdicts' table (not its id), and its note."""
    cells = power_cells_of(row)
    text = words.get(row["id"], row["id"])
    cells[0] = text if len(text) <= 70 else text[:69].rstrip() + "…"
    return {"cells": cells, "note": row["note"]}


def floor_order(name: str) -> tuple:
    """Ground floor first, then by floor number (2nd, 4th, 7th), as the paper lists them."""
    number = re.match(r"\d+", name)
    return (0 if name.lower().startswith("ground") else 1, int(number[0]) if number else 0, name)


def per_fold(rows: list[Row]) -> dict:
    """Each Table I approach's F1 per test floor (mean over its seeds, percent)."""
    folds = sorted(
        {k[3:] for r in rows if r.run for k in r.run.data.metrics if k.startswith("f1.")},
        key=floor_order,
    )
    values = []
    for r in rows:
        if r.run is None:
            continue
        runs = r.seeds or [r.run]
        f1 = [np.mean([logged(x, f"f1.{f}", math.nan) for x in runs]) for f in folds]
        values.append({"label": " ".join(r.label), "f1": f1})
    top = max((v for row in values for v in row["f1"] if not math.isnan(v)), default=1.0)
    for row in values:
        row["cells"] = [
            {"text": "" if math.isnan(v) else f"{v:.1f}", "shade": 0 if math.isnan(v) else v / top}
            for v in row["f1"]
        ]
    return {"folds": folds, "rows": values}


def starting_nets(runs) -> list[tuple[str, str]]:
    """(file name, digest) of every net the runs started from (`tracking.fold_runs.weight_tags`),
    by file, each once, whichever key (`model.weights.<key>`) named it."""
    nets = set()
    for run in runs:
        for key, digest in run.data.tags.items():
            if key.startswith("weights_digest."):
                source = key.removeprefix("weights_digest.")
                nets.add((Path(run.data.tags.get(f"weights.{source}", source)).name, digest))
    return sorted(nets)


def provenance(
    rows: list[Row], uri: str, environment: dict, git: dict, shipped: bool = False
) -> dict:
    """Where the rows' runs, code, data and nets come from. `shipped`: the page is the
    committed `results/` one, whose store ships as `results/mlflow` (`tools.store pack`)."""
    runs = pooled_runs(rows)
    tags = runs[0].data.tags if runs else {}
    weights = starting_nets(runs)
    link = uri.rstrip("/") if uri.startswith(("http://", "https://")) else None
    return {
        "commit": git.get("commit", "?"),
        "dirty": git.get("dirty", "?"),
        "runs_commit": sorted({x.data.tags.get("mlflow.source.git.commit", "?") for x in runs}),
        "data_digest": tags.get("data_digest", "?"),
        "data_root": tags.get("data_root", "?"),
        "weights": weights,
        "cpu": environment.get("cpu", {}),
        "python": environment.get("python", "?"),
        "platform": environment.get("platform", "?"),
        "packages": {
            k: v
            for k, v in environment.get("packages", {}).items()
            if k in ("torch", "numpy", "mlflow", "hydra-core", "opencv-python-headless", "dvc")
        },
        "uri": uri if link is None else link,
        "shipped": shipped,
        "runs": [
            {
                "row": r.title,
                "ids": [
                    {
                        "id": x.info.run_id,
                        "seed": x.data.tags.get("seed", "?"),
                        "href": None
                        if link is None
                        else f"{link}/#/experiments/{x.info.experiment_id}/runs/{x.info.run_id}",
                    }
                    for x in (r.seeds or [r.run])
                ],
            }
            for r in rows
            if r.run is not None
        ],
    }


def summary(rows: list[Row], experiment: str, environment: dict) -> dict:
    runs = pooled_runs(rows)
    tags = runs[0].data.tags if runs else {}
    starts = [x.info.start_time for x in runs if x.info.start_time]
    ends = [x.info.end_time for x in runs if x.info.end_time]
    params = runs[0].data.params if runs else {}
    commits = {x.data.tags.get("mlflow.source.git.commit", "") for x in runs}
    return {
        "experiment": experiment,
        "profile": tags.get("profile", "?"),
        "data": params.get("data.name", "?"),
        "data_digest": tags.get("data_digest", "?")[:16],
        "seeds": seed_counts(rows),
        "grid": grid_named(rows, params.get("grid", "?")),
        "cpu": environment.get("cpu", {}).get("model", "?"),
        "isa": environment.get("cpu", {}).get("isa", "?"),
        "kernels": kernel_text(environment),
        "span_min": (max(ends) - min(starts)) / 60000 if starts and ends else None,
        "timing": pipeline_timing(commits),
        "runs": len(runs),
    }


def kernel_text(environment: dict) -> str:
    """The kernels' SIMD level and MKL's code path the report ran at (environment.json)."""
    level, mkl = environment.get("kernels", "?"), environment.get("mkl_cbwr", "?")
    return f"kernels at {level}, MKL path {mkl}"


def pipeline_timing(commits: set[str]) -> dict | None:
    """The measured record of the pipeline (`docs/timing.json`, `python -m trip_exp.tools.timing`)
    when it timed the commit these runs were made at: the one figure the README, `--help` and
    this page give; None for other runs (their own span is shown instead)."""
    if not TIMING_RECORD.is_file():
        return None
    record = json.loads(TIMING_RECORD.read_text())
    made = str(record.get("commit", "")) or "-"
    return record if any(c.startswith(made) for c in commits) else None


def grid_named(rows: list[Row], grid: str) -> str:
    """The `grid` the runs name, and that none ran where every row's runs are one point."""
    ran = any(r.points > 1 for r in rows if r.run is not None)
    return grid if ran else f"{grid}, not run: one point per approach"


def render(
    out: Path,
    rows,
    verdicts,
    powers,
    experiment: str,
    uri: str,
    environment: dict,
    git: dict,
    note: str,
    shipped: bool = False,
):
    """Write out/report.html from the figures already in `out` and the rows."""
    import jinja2

    template = jinja2.Template(
        TEMPLATE.read_text(), autoescape=True, undefined=jinja2.StrictUndefined
    )
    figures = {k: data_uri(out / name) for k, name in FIGURES.items() if (out / name).is_file()}
    words = {v.claim["id"]: v.claim["words"] for v in verdicts}
    page = template.render(
        summary=summary(rows, experiment, environment),
        note=note,
        interval=INTERVAL_SENTENCE,
        claims_intro=claims_intro(verdicts).replace("**", ""),
        verdicts=verdict_rows(verdicts),
        table1=table([r for r in rows if r.table == "I"]),
        table2=table([r for r in rows if r.table == "II"]),
        folds=per_fold([r for r in rows if r.table == "I"]),
        protocol=protocol(rows),
        provenance=provenance(rows, uri, environment, git, shipped),
        power={"header": POWER_HEADER, "rows": [power_cells(r, words) for r in powers]},
        figures=figures,
    )
    (out / "report.html").write_text(page)
    return out / "report.html"
