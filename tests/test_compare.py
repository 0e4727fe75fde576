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
    assert "1 of 3 verdicts identical; between decisive verdicts: z" in text


def test_bit_for_bit_masks_run_ids_only_and_reads_the_nets_from_dvc_lock(tmp_path):
    """Files equal but for run ids are identical; any other byte is not; the nets' md5s come
    from the dvc.lock beside each folder; cells are counted inside the other's intervals;
    supported against equivalent is a move between decisive verdicts."""
    runs = [tmp_path / x for x in ("a", "b")]
    ids, verdicts = ("1" * 32, "2" * 32), ("supported", "equivalent")
    for folder, run_id, verdict in zip(runs, ids, verdicts, strict=True):
        folder.mkdir()
        row = {"f1": 30.0, "f1_ci95_low": 25.0, "f1_ci95_high": 35.0, "recall": 40.0}
        (folder / "results").mkdir()
        (folder / "results" / "metrics.json").write_text(json.dumps({"table1": {"x": row}}))
        with (folder / "results" / "claims.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, FIELDS)
            w.writeheader()
            w.writerow({"id": "c", "ours": 1.0, "ci_low": 0.5, "ci_high": 2.0, "verdict": verdict})
        (folder / "results" / "table1.md").write_text(f"| x | 30.0 | run {run_id} |\n")
        (folder / "results" / "report.html").write_text(f"made {folder}")  # not compared
        lock = {"stages": {"pretrain": {"outs": [{"path": "data/pretrained/rgb.pt", "md5": "aa"}]}}}
        (folder / "dvc.lock").write_text(json.dumps(lock))
    a, b = (x / "results" for x in runs)
    text, summary = compare(a, b)
    assert summary["files_differ"] == [
        "claims.csv"
    ]  # the verdict; table1.md differs in its id only
    assert summary["nets_differ"] == [] and summary["nets_compared"] == 1
    assert (summary["inside"], summary["cells"]) == (1, 1) and summary["opposite"] == ["c"]
    assert "not bit for bit: 2 of 3 files identical but run ids (differ: claims.csv)" in text
    (runs[1] / "dvc.lock").write_text(json.dumps({"stages": {"p": {"outs": [
        {"path": "data/pretrained/rgb.pt", "md5": "bb"}]}}}))  # fmt: skip
    assert compare(a, b)[1]["nets_differ"] == ["data/pretrained/rgb.pt"]
    # a lock keeps a removed stage's entry: with a dvc.yaml beside it, only its stages count
    for folder, md5 in zip(runs, ("aa", "cc"), strict=True):
        (folder / "dvc.yaml").write_text(json.dumps({"stages": {"pretrain": {"cmd": "x"}}}))
        (folder / "dvc.lock").write_text(json.dumps({"stages": {
            "pretrain": {"outs": [{"path": "data/pretrained/rgb.pt", "md5": "aa"}]},
            "pretrain_old": {"outs": [{"path": "data/pretrained/rgb.pt", "md5": md5}]},
        }}))  # fmt: skip
    assert compare(a, b)[1]["nets_differ"] == []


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
