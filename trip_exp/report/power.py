"""``python -m trip_exp.report.power [--tracking-uri URI] [--experiment NAME] [--receipts DIR]
[--out FILE] [--resamples N] [--clusters C ...]``: how far each of the paper's claims can be
decided with the committed design, and what design would decide it.

Per claim: the design it was judged on (seeds, test frames, resampling units: frames, or
blocks of `evidence.CLUSTER` consecutive frames), the standard error of its difference split
into the seeds' and the frames' share, the minimum detectable difference (MDD: the smallest
true difference the 95 % test finds with 80 % power), the power at the paper's own
difference, and the fewest seeds (3 to 20) that give 80 % power at each multiple (1, 2, 4, 8)
of the test frames, both to support the paper's difference and to show equivalence within
the claims' margin when the true difference is 0. Predictions scale the measured variance
components (`verdicts.mdd_at`, `intervals.Estimate.scaled`): the seeds' by n / seeds, the
frames' by 1 / multiple; they hold as far as the next seeds and frames behave as these did.

Reads the store as the report does (`build`: the runs the receipts name, the rows' selection,
the frame statistics, the same intervals and verdicts). Prints a table; `--out` also writes
it as JSON (`.json`) or Markdown (any other suffix); the rows themselves are
`design.power_rows`, which the report stage also writes (`results/power.md`, report.html).
`--clusters 1 2 4 8` adds each claim's frames' SE at those block sizes (`blocks`), to choose
how many consecutive frames to resample together.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

from .design import markdown, power_rows, test_frames, text_table


def load_verdicts(
    uri: str, experiment: str, receipts: Path | None, resamples: int | None, clusters=()
):
    """The report's verdicts on a store, each table's test frames (`build`'s loading), and
    per claim its frames' SE and units at each block size of `clusters` (`blocks`)."""
    from . import build, evidence
    from .tables import extra_rows, paper_rows, select

    client, _, runs = build.load_runs(uri, experiment)
    if receipts is not None:
        wanted = build.receipt_runs(receipts)
        runs = [r for r in runs if r.info.run_id in wanted]
    rows = paper_rows()
    rows += extra_rows(rows, runs)
    select(rows, runs)
    resamples = resamples or evidence.RESAMPLES
    with tempfile.TemporaryDirectory(prefix="power-") as tmp:
        stats, values = build.add_intervals(client, rows, Path(tmp), resamples)
    paper = {t: {r.key: r.paper for r in rows if r.table == t} for t in ("I", "II")}
    claims = evidence.load_claims()
    verdicts = evidence.evaluate_claims(claims, paper, stats, resamples, values=values)
    return verdicts, test_frames(stats), blocks(claims, paper, stats, resamples, clusters)


def blocks(claims, paper, stats, resamples: int, clusters) -> dict[str, dict[int, tuple]]:
    """Claim -> block size -> (frames' SE, units): consecutive frames resampled together.
    Where frames are correlated the SE grows with the block until the block spans the
    correlation, then levels off: the block size to use is where it levels off."""
    from . import evidence

    out: dict[str, dict[int, tuple]] = {}
    for c in clusters:
        for v in evidence.evaluate_claims(claims, paper, stats, resamples, cluster=c):
            if v.frame_var is not None and v.claim["kind"] != "wins":
                out.setdefault(v.claim["id"], {})[c] = (math.sqrt(v.frame_var), v.n_units)
    return out


def blocks_table(found: dict[str, dict[int, tuple]]) -> str:
    if not found:
        return ""
    sizes = sorted({c for by in found.values() for c in by})
    lines = ["frames' SE (units) by block size: " + ", ".join(f"{c} frames" for c in sizes)]
    for cid, by in found.items():
        cells = [f"{by[c][0]:.2f} ({by[c][1]})" if c in by else "" for c in sizes]
        lines.append(f"{cid}: " + "  ".join(cells))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from . import evidence
    from .build import ReportError

    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.report.power",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--tracking-uri", default=None, help="MLflow store (default: the report's)")
    parser.add_argument("--experiment", default="dvc-cpu", help="default: dvc-cpu")
    parser.add_argument("--receipts", type=Path, default=None, help="only the runs they name")
    parser.add_argument("--out", type=Path, default=None, help="also write .json or .md here")
    parser.add_argument("--resamples", type=int, default=None, help="frame resamples")
    parser.add_argument(
        "--clusters", type=int, nargs="*", default=[], help="block sizes to compare (`blocks`)"
    )
    args = parser.parse_args(argv)
    from trip_exp.tracking.store import default_uri

    uri = args.tracking_uri or default_uri()
    try:
        verdicts, frames, found = load_verdicts(
            uri, args.experiment, args.receipts, args.resamples, args.clusters
        )
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rows = power_rows(verdicts, frames, evidence.CLUSTER)
    print(text_table(rows))
    if found:
        print("\n" + blocks_table(found))
    if args.out is not None:
        text = json.dumps(rows, indent=1) if args.out.suffix == ".json" else markdown(rows)
        args.out.write_text(text if text.endswith("\n") else text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
