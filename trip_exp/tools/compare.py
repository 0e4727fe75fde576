"""``python -m trip_exp.tools.compare A B``: two results folders side by side, e.g. the committed
`results/` and a rerun's with other rounding (docs/evidence.md, "Robustness").

Prints, as Markdown: each approach's F1 in both with the difference, each claim's verdict in
both, and the tests of a rerun (docs/reproducibility.md):
- bit for bit: every file of A that B has, byte for byte once MLflow run ids are masked
  (report.html, which names commits, stores and dates, left out), and the pretrained nets'
  digests in the `dvc.lock` beside each folder;
- by design: how many verdicts are identical, whether any claim moved between two decisive
  verdicts (supported, contradicted, equivalent), and how many of B's cell means lie inside
  A's 95 % intervals, beside the share expected if B were another draw of A's design on the
  same test frames (`expected_inside`; a simulation test checks it).
Exit 0, or 2 naming a folder that has no `metrics.json` or `claims.csv`.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from itertools import permutations
from pathlib import Path

import numpy as np
import yaml

from trip_exp.errors import USER_EXIT, UserError

DECISIVE = ("supported", "contradicted", "equivalent")
OPPOSITE = set(permutations(DECISIVE, 2))
RUN_ID = re.compile(rb"\b[0-9a-f]{32}\b")
NOT_COMPARED = {"report.html"}  # names the commit, the store and the day it was made


def differing_files(a: Path, b: Path) -> tuple[list[str], int]:
    """Files of A that B has and that differ once run ids are masked; and how many compared."""
    differ, compared = [], 0
    files = (p for p in a.rglob("*") if p.is_file() and p.name not in NOT_COMPARED)
    # the shipped store (`tools.store`) holds the runs themselves: ids, times, hosts
    for path in sorted(p for p in files if "mlflow" not in p.relative_to(a).parts[:1]):
        other = b / path.relative_to(a)
        if not other.is_file():
            continue
        compared += 1
        if RUN_ID.sub(b"<run>", path.read_bytes()) != RUN_ID.sub(b"<run>", other.read_bytes()):
            differ.append(str(path.relative_to(a)))
    return differ, compared


def net_digests(results: Path) -> dict[str, str]:
    """The pretrained nets' md5s in the dvc.lock beside a results folder ({} without one)."""
    lock = results.parent / "dvc.lock"
    if not lock.is_file():
        return {}
    stages = yaml.safe_load(lock.read_text()).get("stages", {})
    pipeline = results.parent / "dvc.yaml"  # a lock keeps the entries of stages since removed
    if pipeline.is_file():
        defined = set(yaml.safe_load(pipeline.read_text()).get("stages", {}))
        stages = {k: v for k, v in stages.items() if k.split("@")[0] in defined}
    return {
        out["path"]: out["md5"]
        for stage in stages.values()
        for out in stage.get("outs", [])
        if str(out.get("path", "")).endswith(".pt")
    }


def inside_intervals(a: Path, b: Path) -> tuple[int, list[tuple[str, str, str]]]:
    """How many of B's cell means lie inside A's 95 % intervals, and the cells both have
    ((table, approach, metric))."""
    ta, tb = (json.loads((x / "metrics.json").read_text()) for x in (a, b))
    inside, cells = 0, []
    for table in ("table1", "table2"):
        for name, row in ta.get(table, {}).items():
            other = tb.get(table, {}).get(name, {})
            for key in row:
                low, high = row.get(f"{key}_ci95_low"), row.get(f"{key}_ci95_high")
                if low is None or high is None or other.get(key) is None:
                    continue
                cells.append((table, name, key))
                inside += low <= other[key] <= high
    return inside, cells


def per_seed_values(folder: Path) -> dict[tuple[str, str, str], list[float]]:
    """A results folder's `per_seed.csv`: (table, approach, metric) -> the value at each seed."""
    values: dict[tuple[str, str, str], list[float]] = {}
    with (folder / "per_seed.csv").open() as f:
        for row in csv.DictReader(f):
            key = (row["table"], row["approach"], row["metric"])
            values.setdefault(key, []).append(float(row["value"]))
    return values


def expected_inside(a: Path, cells: list[tuple[str, str, str]]) -> float | None:
    """The share of another run's means of `cells` expected inside A's 95 % intervals if that
    run were another draw of A's design (new seeds, the same test frames), from A's per-seed
    values (`per_seed.csv`) and its intervals' frame parts (`metrics.json`), each cell's seed
    sd taken as its truth (`report.intervals.another_draw_inside`). None for results made
    before the frame parts were written."""
    if not (a / "per_seed.csv").is_file():
        return None
    from trip_exp.report.intervals import another_draw_inside

    values = per_seed_values(a)
    tables = json.loads((a / "metrics.json").read_text())
    sds, ns, frame_ses, frame_dfs = [], [], [], []
    for table, name, key in cells:
        row, numeral = tables[table][name], "I" if table == "table1" else "II"
        frame_se, seeds = row.get(f"{key}_frame_se"), values.get((numeral, name, key), [])
        if frame_se is None or len(seeds) < 2:
            return None  # every compared cell, or no figure
        sds.append(float(np.std(seeds, ddof=1)))
        ns.append(len(seeds))
        frame_ses.append(frame_se)
        frame_dfs.append(row["frame_df"])
    if not sds:
        return None
    return float(np.mean(another_draw_inside(sds, ns, frame_ses, frame_dfs)))


def read(folder: Path) -> tuple[dict, dict]:
    """({approach: F1}, {claim: row of claims.csv}) of a results folder."""
    metrics, claims = folder / "metrics.json", folder / "claims.csv"
    for path in (metrics, claims):
        if not path.is_file():
            raise UserError(
                f"{path}: no such file (a results folder has metrics.json and claims.csv)"
            )
    tables = json.loads(metrics.read_text())
    f1 = {
        f"{table}:{name}": row["f1"]
        for table in ("table1", "table2")
        for name, row in tables.get(table, {}).items()
        if name != "trivial" and row.get("f1") is not None
    }
    with claims.open() as f:
        return f1, {row["id"]: row for row in csv.DictReader(f)}


def verdict(row: dict) -> str:
    if not row.get("ours"):  # a claim whose approaches did not run ("not run")
        return row["verdict"]
    if not row.get("ci_low") or not row.get("ci_high"):  # a claim with no interval (`wins`)
        return f"{float(row['ours']):+.2f} {row['verdict']}"
    low, high = float(row["ci_low"]), float(row["ci_high"])
    return f"{float(row['ours']):+.2f} [{low:+.2f}, {high:+.2f}] {row['verdict']}"


def compare(a: Path, b: Path) -> tuple[str, dict]:
    """The Markdown report and its summary ({identical, judged, opposite, f1_moves})."""
    (f1_a, claims_a), (f1_b, claims_b) = read(a), read(b)
    lines = [f"A: {a}, B: {b}", ""]
    lines += [f"| approach | F1 {a} | F1 {b} | difference |", "|---|---:|---:|---:|"]
    moves = []
    for name in f1_a:
        if name in f1_b:
            moves.append(f1_b[name] - f1_a[name])
            # metrics.json's two decimals as they are: rounding them to one would round twice
            lines.append(f"| {name} | {f1_a[name]:.2f} | {f1_b[name]:.2f} | {moves[-1]:+.2f} |")
    lines += ["", f"| claim | {a} | {b} |", "|---|---|---|"]
    same, opposite = 0, []
    shared = [c for c in claims_a if c in claims_b]
    for claim in shared:
        va, vb = claims_a[claim]["verdict"], claims_b[claim]["verdict"]
        same += va == vb
        if (va, vb) in OPPOSITE:
            opposite.append(claim)
        lines.append(f"| {claim} | {verdict(claims_a[claim])} | {verdict(claims_b[claim])} |")
    differ, compared = differing_files(a, b)
    nets_a, nets_b = net_digests(a), net_digests(b)
    nets_differ = sorted(k for k in nets_a if k in nets_b and nets_a[k] != nets_b[k])
    inside, compared_cells = inside_intervals(a, b)
    cells, expected = len(compared_cells), expected_inside(a, compared_cells)
    summary = {
        "identical": same, "judged": len(shared), "opposite": opposite, "f1_moves": moves,
        "files_differ": differ, "files_compared": compared, "nets_differ": nets_differ,
        "nets_compared": len(set(nets_a) & set(nets_b)), "inside": inside, "cells": cells,
        "expected_inside": expected,
    }  # fmt: skip
    spread = f"{min(moves):+.1f} to {max(moves):+.1f}" if moves else "none compared"
    mean_abs = sum(abs(m) for m in moves) / len(moves) if moves else 0.0
    bits = "bit for bit" if not differ and not nets_differ else "not bit for bit"
    lines += [
        "",
        f"F1 moved {spread} points (mean absolute {mean_abs:.1f}); {same} of {len(shared)} "
        f"verdicts identical; between decisive verdicts: "
        + (", ".join(opposite) if opposite else "none")
        + f"; {inside} of {cells} cell means of B inside A's 95 % intervals"
        + (f" ({100 * inside / cells:.0f} %)" if cells else "")
        + (
            f", {100 * expected:.0f} % expected for another draw of A's design on the same frames"
            " (more than 95 %: the frames' error is shared, only the seeds' differs)."
            if expected is not None
            else "."
        ),
        f"{bits}: {compared - len(differ)} of {compared} files identical except for run ids"
        + (f" (differ: {', '.join(differ)})" if differ else "")
        + f"; {summary['nets_compared'] - len(nets_differ)} of {summary['nets_compared']} "
        "pretrained nets identical (dvc.lock)"
        + (f" (differ: {', '.join(nets_differ)})" if nets_differ else ""),
    ]
    return "\n".join(lines) + "\n", summary


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m trip_exp.tools.compare RESULTS_A RESULTS_B", file=sys.stderr)
        return USER_EXIT
    try:
        text, _ = compare(Path(argv[0]), Path(argv[1]))
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return USER_EXIT
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
