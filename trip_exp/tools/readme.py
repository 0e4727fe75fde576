"""``python -m trip_exp.tools.readme``: rewrite the README's results section from `results/`.

The section between `<!-- results:start -->` and `<!-- results:end -->` quotes Table I and the
claims exactly as the report wrote them (the claims' wording shortened), so the README cannot
drift from the committed results; a test checks that it is up to date.
"""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

from trip_exp.config import PROJECT_ROOT
from trip_exp.report.text import INTERVAL_SENTENCE

START, END = "<!-- results:start -->", "<!-- results:end -->"
CLAIM_CHARS = 90


def table_lines(markdown: str) -> list[str]:
    return [line for line in markdown.splitlines() if line.startswith("|")]


def shorten_claim(row: str) -> str:
    cells = row.split("|")
    claim = cells[1].strip()
    if len(claim) > CLAIM_CHARS:
        cells[1] = f" {claim[:CLAIM_CHARS].rstrip()}… "
    return "|".join(cells)


def section(results: Path) -> str:
    """The README's results section as `results/` says it."""
    table1 = table_lines((results / "table1.md").read_text())
    claims = table_lines((results / "claims.md").read_text())
    lines = [
        START,
        textwrap.fill(
            "**Table I** (`results/table1.md`): each cell ours ± the seeds' sd [interval] / the "
            "paper's (difference), percent, at the max-F1 point of the fold-averaged curves; the "
            f"interval: {INTERVAL_SENTENCE}; the last row is the everything-is-trip predictor "
            "on the same folds.",
            92,
        ),
        "",
        *table1,
        "",
        textwrap.fill(
            "**The paper's claims** (`results/claims.md`; seeds paired by index, the same test "
            f"frames; ours [{INTERVAL_SENTENCE}]; the verdicts' rules and error rates: "
            "docs/evidence.md):",
            92,
        ),
        "",
        *claims[:2],
        *(shorten_claim(row) for row in claims[2:]),
        END,
    ]
    return "\n".join(lines)


def rewrite(readme: Path, results: Path) -> bool:
    """Put `section(results)` into `readme`; whether it changed."""
    text = readme.read_text()
    if START not in text or END not in text:
        raise ValueError(f"{readme} has no {START} ... {END} section")
    head, rest = text.split(START, 1)
    tail = rest.split(END, 1)[1]
    new = head + section(results) + tail
    readme.write_text(new)
    return new != text


def main() -> int:
    readme, results = PROJECT_ROOT / "README.md", PROJECT_ROOT / "results"
    changed = rewrite(readme, results)
    print(f"{readme}: results section {'rewritten' if changed else 'already up to date'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
