"""`python -m trip_exp.tools.prediction`: the committed design's predicted interval widths
against the results' own, within 20 %."""

from __future__ import annotations

import csv
import json

from trip_exp.tools import prediction


def write(tmp_path, widths: dict[str, tuple[float, float] | None]):
    pred = {
        "made": "before", "design_from": "3 x 118", "design_to": "5 x 236",
        "claims": {c: {"old_width": 6.0, "pred_width": 4.0} for c in widths},
    }  # fmt: skip
    (tmp_path / "pred.json").write_text(json.dumps(pred))
    with (tmp_path / "claims.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["id", "ci_low", "ci_high", "verdict"])
        w.writeheader()
        for claim, ends in widths.items():
            if ends is not None:
                w.writerow({"id": claim, "ci_low": ends[0], "ci_high": ends[1], "verdict": "x"})
    return ["--prediction", str(tmp_path / "pred.json"), "--claims", str(tmp_path / "claims.csv")]


def test_widths_within_the_tolerance_pass_and_others_fail(tmp_path, capsys):
    args = write(tmp_path, {"a": (-2.0, 2.3), "b": (1.0, 4.5)})  # 4.3 and 3.5 against 4.0
    assert prediction.main(args) == 0
    assert "within 20 %: 2 of 2" in capsys.readouterr().out
    args = write(tmp_path, {"a": (-2.0, 2.3), "b": (0.0, 5.0), "c": None})  # 5.0: 1.25
    assert prediction.main(args) == 1
    out = capsys.readouterr().out
    assert "| b | 6.00 | 4.00 | 5.00 | 1.25 | x |" in out
    assert "off: b" in out and "not in the results: c" in out


def test_a_missing_file_is_named(tmp_path, capsys):
    assert prediction.main(["--claims", str(tmp_path / "none.csv")]) == 2
    assert "none.csv" in capsys.readouterr().err
