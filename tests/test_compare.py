"""`python -m trip_exp.tools.compare`: two results folders' F1s and verdicts side by side."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

from trip_exp.tools.compare import compare

FIELDS = ["id", "ours", "ci_low", "ci_high", "verdict"]


def results(folder, f1s: dict, verdicts: dict):
    folder.mkdir()
    table1 = {name: {"f1": v} for name, v in f1s.items()} | {"trivial": {"f1": 7.2}}
    (folder / "metrics.json").write_text(json.dumps({"table1": table1, "table2": {}}))
    with (folder / "claims.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        for claim, v in verdicts.items():
            w.writerow({"id": claim, "ours": 1.0, "ci_low": -1.0, "ci_high": 2.0, "verdict": v})
    return folder


def test_counts_identical_verdicts_and_names_a_flip(tmp_path):
    a = results(
        tmp_path / "a",
        {"none-rgb": 27.4, "none-hha": 38.5},
        {"x": "supported", "y": "inconclusive", "z": "contradicted"},
    )
    b = results(
        tmp_path / "b",
        {"none-rgb": 25.0, "none-hha": 40.0},
        {"x": "supported", "y": "withheld", "z": "supported"},
    )
    text, summary = compare(a, b)
    assert summary["identical"] == 1 and summary["judged"] == 3
    assert summary["opposite"] == ["z"]
    assert [round(m, 1) for m in summary["f1_moves"]] == [-2.4, 1.5]
    assert "| table1:none-rgb | 27.4 | 25.0 | -2.4 |" in text
    assert "1 of 3 verdicts identical; between supported and contradicted: z" in text


def test_a_folder_without_results_is_one_clear_error(tmp_path):
    a = results(tmp_path / "a", {"none-rgb": 27.4}, {"x": "supported"})
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp.tools.compare", str(a), str(tmp_path / "nope")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'nope' / 'metrics.json'}: no such file (a results folder has "
        "metrics.json and claims.csv)"
    ]
