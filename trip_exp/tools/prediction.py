"""``python -m trip_exp.tools.prediction``: each claim's 95 % interval width as predicted for the
committed design before its results existed (`docs/design_prediction.json`, written from the
previous design's store by `report.design`'s scaling) against the width the results have
(`results/claims.csv`), with their ratio and whether it is within the tolerance (20 %).

    python -m trip_exp.tools.prediction [--prediction FILE.json] [--claims results/claims.csv]

Exit 1 when a claim's observed width is off its prediction by more than the tolerance, 2 on a
missing or unreadable file."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from trip_exp.config import PROJECT_ROOT

PREDICTION = PROJECT_ROOT / "docs" / "design_prediction.json"
CLAIMS = PROJECT_ROOT / "results" / "claims.csv"
TOLERANCE = 0.20


def compare(prediction: dict, claims: list[dict]) -> list[dict]:
    """Per predicted claim: old, predicted and observed width, observed / predicted."""
    observed = {row["id"]: row for row in claims}
    rows = []
    for claim, p in prediction["claims"].items():
        row = observed.get(claim)
        if row is None or not row.get("ci_low") or not row.get("ci_high"):
            rows.append({"id": claim, "pred": p["pred_width"], "old": p["old_width"]})
            continue
        width = float(row["ci_high"]) - float(row["ci_low"])
        rows.append({
            "id": claim, "old": p["old_width"], "pred": p["pred_width"], "observed": width,
            "ratio": width / p["pred_width"], "verdict": row["verdict"],
        })  # fmt: skip
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| claim | width, old design | predicted | observed | observed / predicted | verdict |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        if "observed" not in r:
            lines.append(
                f"| {r['id']} | {r['old']:.2f} | {r['pred']:.2f} | not in the results | | |"
            )
            continue
        lines.append(
            f"| {r['id']} | {r['old']:.2f} | {r['pred']:.2f} | {r['observed']:.2f} "
            f"| {r['ratio']:.2f} | {r['verdict']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.tools.prediction",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--prediction", type=Path, default=PREDICTION)
    parser.add_argument("--claims", type=Path, default=CLAIMS)
    args = parser.parse_args(argv)
    try:
        prediction = json.loads(args.prediction.read_text())
        with args.claims.open(newline="") as f:
            claims = list(csv.DictReader(f))
    except (OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rows = compare(prediction, claims)
    print(
        f"{prediction['design_from']} -> {prediction['design_to']} (predicted {prediction['made']})"
    )
    print(table(rows))
    off = [r["id"] for r in rows if "ratio" in r and abs(r["ratio"] - 1) > TOLERANCE]
    missing = [r["id"] for r in rows if "ratio" not in r]
    within = sum("ratio" in r for r in rows) - len(off)
    print(
        f"within {TOLERANCE * 100:.0f} %: {within} of {len(rows)}"
        + (f"; off: {', '.join(off)}" if off else "")
        + (f"; not in the results: {', '.join(missing)}" if missing else "")
    )
    return 1 if off else 0


if __name__ == "__main__":
    sys.exit(main())
