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
    assert "| table1:none-rgb | 27.40 | 25.00 | -2.40 |" in text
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
    assert "not bit for bit: 2 of 3 files identical except for run ids (differ: claims.csv)" in text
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


def write_draw(folder, means: dict, frames: dict | None = None, seeds: dict | None = None):
    """A results folder of F1 cells: means; with `frames` ({cell: (low, high, frame_se,
    frame_df)}) their intervals; with `seeds` per_seed.csv."""
    folder.mkdir()
    rows = {name: {"f1": m} for name, m in means.items()}
    for name, (low, high, se, df) in (frames or {}).items():
        rows[name] |= {"f1_ci95_low": low, "f1_ci95_high": high, "f1_frame_se": se, "frame_df": df}
    (folder / "metrics.json").write_text(json.dumps({"table1": rows, "table2": {}}))
    (folder / "claims.csv").write_text("id,ours,ci_low,ci_high,verdict\n")
    if seeds:
        with (folder / "per_seed.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["table", "approach", "seed", "run_id", "metric", "value"])
            for name, values in seeds.items():
                w.writerows(["I", name, i, "0" * 32, "f1", v] for i, v in enumerate(values))
    return folder


def test_the_expected_share_inside_is_what_another_draw_of_the_design_gives(tmp_path):
    """Simulation: cells of 5 seeds (sd 2) whose test frames add an error shared by every run
    on them (sd 0, 0.5, 1 or 3; its bootstrap estimate on 60 units), intervals as the
    report's (t with Satterthwaite's df over both); A and B the same design on the same
    frames with other seeds. The share of B's means inside A's intervals is the one
    `expected_inside` gives, within 3 binomial standard errors and the 2.5 points by which
    taking each cell's own seed sd as its truth can overstate it (at 3-10 seeds it does so by
    up to 2.2, where the frames' part is a quarter of the seeds'; exact at either end)."""
    import numpy as np
    from scipy import stats

    rng = np.random.default_rng(7)
    cells, n, seed_sd, df_b = 1500, 5, 2.0, 56.0
    names = [f"c{i}" for i in range(cells)]
    for frame_sd in (0.0, 0.5, 1.0, 3.0):
        shared = rng.normal(0, frame_sd, cells)  # the same test frames for both runs
        a = 30 + shared[:, None] + rng.normal(0, seed_sd, (cells, n))
        b = 30 + shared[:, None] + rng.normal(0, seed_sd, (cells, n))
        frame_se = frame_sd * np.sqrt(rng.chisquare(df_b, cells) / df_b)  # bootstrap estimate
        seed_var = a.var(axis=1, ddof=1) / n
        df = (seed_var + frame_se**2) ** 2 / (seed_var**2 / (n - 1) + frame_se**4 / df_b)
        half = stats.t.ppf(0.975, df) * np.sqrt(seed_var + frame_se**2)
        mean_a = a.mean(axis=1)
        intervals = zip(mean_a - half, mean_a + half, frame_se, [df_b] * cells, strict=True)
        folder_a = write_draw(
            tmp_path / f"a{frame_sd}",
            dict(zip(names, mean_a, strict=True)),
            dict(zip(names, intervals, strict=True)),
            dict(zip(names, a.tolist(), strict=True)),
        )
        folder_b = write_draw(
            tmp_path / f"b{frame_sd}", dict(zip(names, b.mean(axis=1), strict=True))
        )
        _, summary = compare(folder_a, folder_b)
        share, expected = summary["inside"] / summary["cells"], summary["expected_inside"]
        se = (expected * (1 - expected) / cells) ** 0.5
        assert abs(share - expected) <= 3 * se + 0.025, (frame_sd, share, expected)
        if frame_sd == 0:
            assert abs(expected - 0.879) < 0.01  # P(|t4| < t4(0.975) / sqrt 2)
    assert expected > 0.97  # frames dominating: nearly every mean inside


def test_results_without_frame_parts_expect_nothing(tmp_path):
    a = write_draw(tmp_path / "a", {"x": 30.0}, seeds={"x": [29.0, 31.0]})
    text, summary = compare(a, a)
    assert summary["expected_inside"] is None and "expected" not in text


def test_a_claim_that_did_not_run_reads_as_such(tmp_path):
    """A results folder of some approaches only (scripts/starting_nets.sh) has claims with no
    value: they read "not run", not a traceback."""
    a = results(tmp_path / "a", {"none-rgb": 27.4}, {"x": "supported"})
    b = results(tmp_path / "b", {"none-rgb": 28.0}, {"x": "not run"})
    with (b / "claims.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerow({"id": "x", "ours": "", "ci_low": "", "ci_high": "", "verdict": "not run"})
    text, summary = compare(a, b)
    assert "| x | +1.00 [-1.00, +2.00] supported | not run |" in text
    assert summary["identical"] == 0
