"""How long the committed pipeline takes is said in one record (`docs/timing.json`, written by
`python -m trip_exp.tools.timing` from `time -v`): the README and `--help` quote it as it is."""

from __future__ import annotations

from trip_exp.config import CONF_DIR, PROJECT_ROOT
from trip_exp.tools.timing import duration, load, params, seed_count, wall_seconds


def test_the_readme_and_help_quote_the_timing_record():
    record = load()
    assert record["duration"] == duration(record["seconds"])
    readme = " ".join((PROJECT_ROOT / "README.md").read_text().split())
    help_text = " ".join((CONF_DIR / "hydra" / "help" / "trip_exp.yaml").read_text().split())
    seeds = record["seeds"]
    assert seeds == seed_count(params()["seeds"])  # the record timed the committed design
    assert f"{seeds} seeds in {record['duration']} (`docs/timing.json`" in readme
    assert f"at {seeds} seeds in {record['duration']} on a {record['cores']}-core CPU" in help_text
    for text in (readme, help_text):  # no other figure for the same pipeline
        assert "about 64 min" not in text and "59 min 57 s" not in text


def test_the_record_reads_time_v():
    assert wall_seconds("\tElapsed (wall clock) time (h:mm:ss or m:ss): 51:46.74\n") == 3106.74
    assert wall_seconds("Elapsed (wall clock) time (h:mm:ss or m:ss): 1:02:03\n") == 3723
    assert duration(3106.74) == "51 min 47 s"
    assert seed_count("0,1,2,3,4") == 5 and seed_count(7) == 1 and seed_count(None) is None


def test_the_committed_report_quotes_the_record_and_other_runs_their_own_span():
    from trip_exp.report.html import pipeline_timing

    record = load()
    page = " ".join((PROJECT_ROOT / "results" / "report.html").read_text().split())
    assert f"took {record['duration']} on {record['cores']} cores" in page
    assert pipeline_timing({record["commit"] + "0" * 33}) == record  # the runs it timed
    assert pipeline_timing({"0123456789abcdef"}) is None  # other runs: their own span
