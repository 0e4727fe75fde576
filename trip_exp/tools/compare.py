"""``python -m trip_exp.tools.compare A B``: two results folders side by side, e.g. the committed
`results/` and a rerun's with other rounding (docs/evidence.md, "Robustness").

Prints, as Markdown: each approach's F1 in both with the difference, each claim's verdict in
both, and the verdict test of "Verdicts that survive a rerun": how many verdicts are identical
and whether any claim moved between supported and contradicted. Exit 0, or 2 naming a folder
that has no `metrics.json` or `claims.csv`.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from trip_exp.errors import USER_EXIT, UserError

OPPOSITE = {("supported", "contradicted"), ("contradicted", "supported")}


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
    if not row.get("ci_low") or not row.get("ci_high"):  # a claim with no interval (`wins`)
        return f"{float(row['ours']):+.2f} {row['verdict']}"
    low, high = float(row["ci_low"]), float(row["ci_high"])
    return f"{float(row['ours']):+.2f} [{low:+.2f}, {high:+.2f}] {row['verdict']}"


def compare(a: Path, b: Path) -> tuple[str, dict]:
    """The Markdown report and its summary ({identical, judged, opposite, f1_moves})."""
    (f1_a, claims_a), (f1_b, claims_b) = read(a), read(b)
    lines = [f"| approach | F1 {a} | F1 {b} | difference |", "|---|---:|---:|---:|"]
    moves = []
    for name in f1_a:
        if name in f1_b:
            moves.append(f1_b[name] - f1_a[name])
            lines.append(f"| {name} | {f1_a[name]:.1f} | {f1_b[name]:.1f} | {moves[-1]:+.1f} |")
    lines += ["", f"| claim | {a} | {b} |", "|---|---|---|"]
    same, opposite = 0, []
    shared = [c for c in claims_a if c in claims_b]
    for claim in shared:
        va, vb = claims_a[claim]["verdict"], claims_b[claim]["verdict"]
        same += va == vb
        if (va, vb) in OPPOSITE:
            opposite.append(claim)
        lines.append(f"| {claim} | {verdict(claims_a[claim])} | {verdict(claims_b[claim])} |")
    summary = {"identical": same, "judged": len(shared), "opposite": opposite, "f1_moves": moves}
    spread = f"{min(moves):+.1f} to {max(moves):+.1f}" if moves else "none compared"
    mean_abs = sum(abs(m) for m in moves) / len(moves) if moves else 0.0
    lines += [
        "",
        f"F1 moved {spread} points (mean absolute {mean_abs:.1f}); {same} of {len(shared)} "
        f"verdicts identical; between supported and contradicted: "
        + (", ".join(opposite) if opposite else "none"),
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
