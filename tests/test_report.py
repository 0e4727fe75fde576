"""The report from an MLflow store, and `dvc repro` end to end in a temporary clone."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from trip_exp.config import PROJECT_ROOT
from trip_exp.report.build import main as report_main
from trip_exp.scoring.metrics import METRICS, THRESHOLDS, UNIT_TAG, in_percent
from trip_exp.tracking.plots import curves_csv
from trip_exp.tracking.runs import Tracker


def fake_curves(scale: float) -> dict[str, np.ndarray]:
    t = THRESHOLDS
    precision = np.clip(0.2 + scale * t, 0, 1)
    recall = np.clip(1 - t, 0, 1)
    f1 = 2 * precision * recall / np.maximum(precision + recall, 1e-9)
    return {
        "threshold": t,
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "trip_iou": f1 / 2,
        "trip_obj_det": recall,
    }


def add_run(
    tracker,
    fusion,
    modality,
    f1,
    val_loss,
    folds="by_floor",
    model="fcn32s_vgg16",
    seed=0,
    lr=None,
    params=None,
    unit="percent",
):
    """An approach run as the pipeline logs one (metrics in percent, tagged so), or as stores
    from before the unit tag hold them (`unit="fraction"`); values are given as fractions."""
    tags = {
        "seed": str(seed),
        "level": "approach",
        "fusion": fusion,
        "modality": modality,
        "model": model,
        "folds": folds,
        "profile": "smoke",
        "data_digest": "abc",
        "mlflow.source.git.commit": "123",
        "threshold": "0.4",
    } | ({UNIT_TAG: "percent"} if unit == "percent" else {})
    scale = 100 if unit == "percent" else 1
    name = "tripnet" if model == "tripnet" else f"{fusion}-{modality}"
    with tracker.run(name, tags) as run_id:
        tracker.client.log_param(run_id, "optimiser.lr", str(lr if lr is not None else val_loss))
        tracker.client.log_param(run_id, "seed", str(seed))
        for key, value in (params or {}).items():
            tracker.client.log_param(run_id, key, value)
        tracker.log_metrics(
            run_id,
            {
                "precision": 0.3 * scale,
                "recall": 0.6 * scale,
                "f1": f1 * scale,
                "trip_iou": 0.2 * scale,
                "trip_obj_det": 0.7 * scale,
                "val_loss": val_loss,
            },
        )
        curves = fake_curves(f1)
        curves = in_percent(curves) if unit == "percent" else curves
        tracker.client.log_text(run_id, curves_csv(curves), "curves.csv")
    return run_id


def test_a_store_of_fractions_gives_the_same_report_as_one_of_percent(tmp_path):
    """Runs tagged `metric_unit: percent` (what the pipeline logs) and older runs that hold
    fractions give the same tables and curves."""
    out = {}
    for unit in ("percent", "fraction"):
        uri = f"sqlite:///{tmp_path}/{unit}.db"
        tracker = Tracker(uri, "units")
        for seed, f1 in ((0, 0.40), (1, 0.44)):
            add_run(tracker, "none", "hha", f1, val_loss=0.2, seed=seed, unit=unit)
        out[unit] = tmp_path / unit
        argv = ["--tracking-uri", uri, "--experiment", "units", "--out", str(out[unit])]
        assert report_main(argv) == 0

    def text(unit, name):  # the run ids differ
        return re.sub(r"\b[0-9a-f]{8,32}\b", "<id>", (out[unit] / name).read_text())

    for name in ("table1.md", "table1.csv", "curves/table1-none-hha.csv"):
        assert text("percent", name) == text("fraction", name), name
    lines = (out["percent"] / "table1.md").read_text().splitlines()
    row = next(line for line in lines if "| HHA |" in line)
    assert "**42.0** ± 2.8" in row
    header, first = (out["percent"] / "curves/table1-none-hha.csv").read_text().splitlines()[:2]
    assert header.startswith("threshold,precision") and float(first.split(",")[2]) == 100.0


def test_reporting_the_same_runs_again_adds_no_metric_history(tmp_path):
    """The intervals go onto the approach run once; a second report of the unchanged runs
    leaves its metric history as it was, a changed interval is logged."""
    from types import SimpleNamespace

    from trip_exp.report.logged import log_intervals

    tracker = Tracker(f"sqlite:///{tmp_path}/again.db", "again")
    run_id = add_run(tracker, "none", "hha", 0.4, val_loss=0.2)
    lengths = []
    for low in (30.0, 30.0, 31.0):  # each report reads the runs afresh
        run, ci = tracker.client.get_run(run_id), {m: (low, 50.0) for m in METRICS}
        row = SimpleNamespace(run=run, ci=ci)
        log_intervals(tracker.client, [row])
        lengths.append(len(tracker.client.get_metric_history(run_id, "ci95_low.f1")))
    assert lengths == [1, 1, 2]
    assert tracker.client.get_run(run_id).data.metrics["ci95_low.f1"] == 31.0


def test_report_tables_select_by_validation_loss(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "trip_exp-smoke-synthetic")
    chosen = add_run(tracker, "none", "rgb", 0.40, val_loss=0.20)
    worse = add_run(tracker, "none", "rgb", 0.50, val_loss=0.30)  # grid point, higher val loss
    add_run(tracker, "mid", "hha", 0.45, val_loss=0.25)
    add_run(tracker, "none", "rgb", 0.55, val_loss=0.2, folds="ground_floor")
    add_run(tracker, "none", "rgb", 0.10, val_loss=0.2, folds="ground_floor", model="tripnet")
    out = tmp_path / "results"
    assert (
        report_main(
            ["--tracking-uri", uri, "--experiment", "trip_exp-smoke-synthetic", "--out", str(out)]
        )
        == 0
    )
    assert "4/14 rows have a finished run" in capsys.readouterr().out
    md = (out / "table1.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| ") and "Fusion" not in line]
    assert len(rows) == 11
    # ours / paper (difference); ties with the best are bold too
    assert rows[2].startswith("| None | RGB | **30.0** / 43.9 (-13.9)")
    assert "**45.0** / 53.1 (-8.1)" in rows[8]  # mid RGB-HHA has the best F1 of ours: bold
    assert chosen[:8] in rows[2] and worse[:8] not in md
    assert "missing / 39.2" in rows[0] and "no finished run" in rows[0]
    assert "profile `smoke`" in md
    table = list(csv_rows(out / "table1.csv"))
    assert table[2]["ours_f1"] == "40.00" and table[2]["paper_f1"] == "50.8"
    assert table[2]["grid_points"] == "2" and table[2]["run_id"] == chosen
    tex = (out / "table1.tex").read_text()
    assert "\\toprule" in tex and "\\textbf{45.0}" in tex and "Late Prop." in tex
    t2 = (out / "table2.md").read_text()
    assert "| TripNet | RGB |" in t2 and "| None | RGB | **30.0** / 56.7" in t2
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["table1"]["none-rgb"]["f1"] == 40.0 and "tripnet" in metrics["table2"]
    for name in ("fig_pr_nonfusion", "fig_pr_fusion", "fig_iou_objdet"):
        assert (out / f"{name}.png").stat().st_size > 1000 and (out / f"{name}.pdf").is_file()
    assert (out / "curves" / "table1-none-rgb.csv").is_file()
    arts = {a.path for a in tracker.client.list_artifacts(chosen, "report")}
    assert "report/fig_pr_nonfusion.png" in arts
    # One place in MLflow compares the approaches: the report run.
    exp = tracker.client.get_experiment(tracker.experiment_id)
    (report,) = tracker.client.search_runs([exp.experiment_id], "tags.level = 'report'")
    logged = {a.path for a in tracker.client.list_artifacts(report.info.run_id)}
    assert {"table1.json", "table2.json", "claims.md", "fig_pr_nonfusion.png"} <= logged
    table = tracker.client.load_table(exp.experiment_id, "table1.json", [report.info.run_id])
    assert len(table) == 11 and "f1_ours" in table and "f1_paper" in table
    assert "Tables I and II" in report.data.tags["mlflow.note.content"]
    assert not list(tmp_path.glob(".report-*"))  # the temporary folder is gone


def test_an_exploratory_run_gets_its_own_row_not_the_papers(tmp_path):
    """Late overlay's validation loss does not depend on `fusion.combine`, so a newer run
    with `combine=max` used to win the tie and replace the paper's row. A row is an identity:
    the registered approach with its registered settings; other settings are a row of their own."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "explore")
    paper = add_run(
        tracker, "late_overlay", "hha", 0.40, 0.2, params={"fusion.combine": "probabilities"}
    )
    tried = add_run(tracker, "late_overlay", "hha", 0.30, 0.2, params={"fusion.combine": "max"})
    out = tmp_path / "r"
    assert report_main(["--tracking-uri", uri, "--experiment", "explore", "--out", str(out)]) == 0
    lines = (out / "table1.md").read_text().splitlines()
    (row,) = [line for line in lines if line.startswith("| Late Overl. | RGB-HHA |")]
    assert paper[:8] in row and "40.0" in row and tried[:8] not in row
    (extra,) = [line for line in lines if "RGB-HHA (combine=max)" in line]
    assert tried[:8] in extra and "30.0" in extra and "/ –" in extra
    table = list(csv_rows(out / "table1.csv"))
    assert [r["run_id"] for r in table if r["fusion"] == "late_overlay" and r["run_id"]] == [
        paper,
        tried,
    ]


def test_seeds_of_one_grid_point_are_pooled(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "seeds")
    for seed, f1 in ((0, 0.40), (1, 0.44), (2, 0.48)):
        add_run(tracker, "none", "hha", f1, val_loss=0.2 + seed / 100, seed=seed, lr=1)
    add_run(tracker, "none", "hha", 0.9, val_loss=0.22, lr=2)  # another point, higher mean loss
    for seed in range(3):  # Table II's HHA row
        add_run(tracker, "none", "hha", 0.6, val_loss=0.2, folds="ground_floor", seed=seed)
    out = tmp_path / "r"
    assert report_main(["--tracking-uri", uri, "--experiment", "seeds", "--out", str(out)]) == 0
    row = next(line for line in (out / "table1.md").read_text().splitlines() if "| HHA |" in line)
    assert "**44.0** ± 4.0 / 46.2" in row  # mean and sd over the three seeds
    assert "3 seeds per approach" in (out / "table1.md").read_text()
    from mlflow import MlflowClient

    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("seeds")
    (report,) = client.search_runs([exp.experiment_id], "tags.level = 'report'")
    assert report.data.params["seeds"] == "3"
    assert report.data.tags[UNIT_TAG] == "percent"  # like every run's metrics
    assert report.data.metrics["f1.none-hha"] == pytest.approx(44.0)
    assert report.data.metrics["f1_sd.none-hha"] == pytest.approx(4.0)  # the seeds' spread
    # Table II's HHA row is named apart, as its runs are, and does not overwrite Table I's.
    assert report.data.metrics["f1.none-hha:ground_floor"] == pytest.approx(60.0)
    pooled = report.data.tags["runs.none-hha"].split(",")
    assert len(pooled) == 3 and report.info.status == "FINISHED"
    logged = {a.path for a in client.list_artifacts(report.info.run_id)}
    assert {"environment.json", "claims.md", "fig_claims.png"} <= logged


def test_the_report_of_your_own_runs_leaves_the_committed_results_alone(
    tmp_path, monkeypatch, capsys
):
    """`python -m trip_exp.report` as the README shows it writes reports/<experiment>/ in the
    working folder, never the committed results/ (only the DVC stage writes that)."""
    import hashlib

    def digests():
        return {
            p: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((PROJECT_ROOT / "results").rglob("*"))
            if p.is_file()
        }

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    add_run(Tracker(uri, "trip_exp-cpu-synthetic"), "none", "hha", 0.4, val_loss=0.2)
    before = digests()
    monkeypatch.chdir(tmp_path)
    assert report_main(["--tracking-uri", uri]) == 0
    assert (tmp_path / "reports" / "trip_exp-cpu-synthetic" / "table1.md").is_file()
    assert "tables and figures in reports/trip_exp-cpu-synthetic" in capsys.readouterr().out
    assert digests() == before


def test_report_refuses_when_no_row_has_a_finished_run(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "only-killed")
    with pytest.raises(KeyboardInterrupt), tracker.run("none-rgb", {"level": "approach"}):
        raise KeyboardInterrupt  # ends KILLED
    out = tmp_path / "r"
    out.mkdir()
    (out / "table1.md").write_text("committed\n")
    code = report_main(["--tracking-uri", uri, "--experiment", "only-killed", "--out", str(out)])
    assert code == 2
    assert "no row of Tables I and II has a finished run" in capsys.readouterr().err
    assert (out / "table1.md").read_text() == "committed\n"  # nothing rewritten


def csv_rows(path):
    import csv

    with open(path) as f:
        yield from csv.DictReader(f)


def test_report_names_a_missing_experiment(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    Tracker(uri, "something-else")
    assert (
        report_main(["--tracking-uri", uri, "--experiment", "nope", "--out", str(tmp_path / "r")])
        == 2
    )
    err = capsys.readouterr().err
    assert "no experiment 'nope'" in err and "something-else" in err
    assert not (tmp_path / "r" / "table1.md").exists()


# --- dvc repro ---------------------------------------------------------------------------------


def working_copy(dst):
    """The working tree (tracked and untracked, not ignored) as a fresh git repository."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\0")
    for name in filter(None, files):
        src = PROJECT_ROOT / name
        if not src.exists() and not src.is_symlink():
            continue
        target = dst / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            target.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, target)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    subprocess.run([*git, "add", "-A"], cwd=dst, check=True)
    subprocess.run([*git, "commit", "-qm", "copy"], cwd=dst, check=True)


def dvc(repo, *args):
    """`dvc ARGS` of this interpreter; the stages' `python` is this interpreter too (first on
    PATH), whatever `python` the shell would find."""
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    return subprocess.run(
        [sys.executable, "-m", "dvc", *args],
        cwd=repo,
        capture_output=True,
        text=True,
        env={**os.environ, "DVC_NO_ANALYTICS": "1", "PATH": path},
    )


def smoke_params(repo, grid: bool):
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["profile"] = "smoke"
    params["launch"] = "hydra/launcher=basic"  # no worker start-up per stage: quicker here
    params["grid"] = "paper" if grid else "default"
    params["seeds"] = "0"  # one seed keeps the smoke pipeline within minutes
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))


def run_pipeline(tmp_path, grid: bool):
    repo = tmp_path / "repo"
    working_copy(repo)
    smoke_params(repo, grid)
    first = dvc(repo, "repro")
    assert first.returncode == 0, first.stdout[-4000:] + first.stderr[-4000:]
    for name in (
        "table1.md",
        "table1.tex",
        "table1.csv",
        "table2.md",
        "metrics.json",
        "fig_pr_fusion.png",
        "fig_iou_objdet.pdf",
        "fig_claims.png",
        "fig_seeds.pdf",
        "environment.json",
    ):
        assert (repo / "results" / name).is_file(), name
    table = (repo / "results" / "table1.md").read_text()
    assert "no finished run" not in table  # all 11 approaches
    assert "| Trivial | everything trip |" in table and "[" in table  # baseline, intervals
    claims = (repo / "results" / "claims.md").read_text()
    verdicts = ("supported", "contradicted", "inconclusive", "withheld")
    assert sum(claims.count(f"**{v}**") for v in verdicts) == len(
        yaml.safe_load((PROJECT_ROOT / "trip_exp" / "report" / "claims.yaml").read_text())["claims"]
    )
    # The smoke profile's nets barely beat the trivial predictor: no verdict from them.
    assert "**withheld** (the nets did not learn:" in claims
    assert "Not clearly above the trivial predictor" in table
    assert "seed variance is not measured" in table
    metrics = json.loads((repo / "results" / "metrics.json").read_text())
    assert "f1_ci95_low" in metrics["table1"]["late_prop-hha"] and "claims" in metrics
    again = dvc(repo, "repro")
    assert again.returncode == 0
    assert "Data and pipelines are up to date" in again.stdout, again.stdout
    return repo


@pytest.mark.slow  # about 2.5 min: keeps the default run under 5 min on 2 cores
def test_dvc_repro_smoke_pipeline(tmp_path):
    repo = run_pipeline(tmp_path, grid=False)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["table1"]["mid"]["modality"] = "hha"  # one fusion's entry changes
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    changed = dvc(repo, "repro")
    assert changed.returncode == 0, changed.stderr[-3000:]
    ran = {
        line.split("'")[1]
        for line in changed.stdout.splitlines()
        if line.startswith("Running stage")
    }
    assert ran == {"table1@mid", "report"}, changed.stdout
    shown = dvc(repo, "metrics", "show", "--json")
    assert shown.returncode == 0 and "table1" in shown.stdout


@pytest.mark.slow
def test_dvc_repro_smoke_pipeline_with_the_papers_grid(tmp_path):
    run_pipeline(tmp_path, grid=True)


def test_report_reads_the_profiles_experiment_by_default(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    Tracker(uri, "trip_exp-cpu-synthetic")
    out = str(tmp_path / "r")
    assert report_main(["--tracking-uri", uri, "--profile", "smoke", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "no experiment 'trip_exp-smoke-synthetic'" in err and "trip_exp-cpu-synthetic" in err


def test_a_report_that_fails_ends_its_run_failed_and_leaves_out_alone(tmp_path, monkeypatch):
    """The report run goes through the `Tracker`: an exception ends it FAILED with the
    reason, never RUNNING, and the output folder is not half written."""
    from trip_exp.report import logged

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "failing")
    add_run(tracker, "none", "rgb", 0.40, val_loss=0.2)

    def broken(*args):
        raise RuntimeError("the store went away")

    monkeypatch.setattr(logged, "_log_report", broken)
    out = tmp_path / "r"
    with pytest.raises(RuntimeError):
        report_main(["--tracking-uri", uri, "--experiment", "failing", "--out", str(out)])
    (report,) = tracker.client.search_runs([tracker.experiment_id], "tags.level = 'report'")
    assert report.info.status == "FAILED"
    assert report.data.tags["error"] == "RuntimeError: the store went away"
    assert report.data.tags["mlflow.source.git.commit"]
    assert not list(out.glob("*"))


def test_the_html_report_is_one_self_contained_page_in_order(tmp_path):
    """results/report.html: the seven sections in order, every image inline, no external URL,
    and the same runs give the same bytes."""
    import re

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "html")
    for seed, f1 in ((0, 0.40), (1, 0.44)):
        add_run(tracker, "none", "hha", f1, val_loss=0.2, seed=seed, lr=1)
    add_run(tracker, "late_prop", "hha", 0.45, val_loss=0.2)
    pages = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert report_main(["--tracking-uri", uri, "--experiment", "html", "--out", str(out)]) == 0
        pages.append((out / "report.html").read_bytes())
    assert pages[0] == pages[1]
    html = pages[0].decode()
    ids = re.findall(r'<h2 id="([a-z]+)">', html)
    assert ids == ["summary", "tables", "figures", "folds", "training", "protocol", "provenance"]
    assert html.index('id="verdicts"') < html.index('id="fig-claims"') < html.index('id="tables"')
    sources = re.findall(r'<img[^>]* src="([^"]+)"', html)
    assert len(sources) >= 5 and all(s.startswith("data:image/png;base64,") for s in sources)
    assert not re.search(r'(src|href)="(https?:)?//', html)  # nothing fetched, no links out
    assert "fusion_beats_single" not in html and "the best fusion approach" in html
    assert "<b>42.0</b> ± 2.8 / 46.2" in html  # None HHA's F1: seed mean ± sd / paper
    assert "<td>Net width (1 = VGG16)</td><td>1.0</td>" in html  # the paper's column
    assert "<td>Data</td><td>trip_dataset</td>" in html
    reports = tracker.client.search_runs([tracker.experiment_id], "tags.level = 'report'")
    for report in reports:  # one per report written
        assert "report.html" in {a.path for a in tracker.client.list_artifacts(report.info.run_id)}


def test_the_protocol_names_what_a_stream_starts_from_without_a_weights_file():
    from trip_exp.report.html import setting_of

    assert setting_of({"model.weights.rgb": "a.pt"}, "model.weights.rgb") == "a.pt"
    assert "twin-pretrained" in setting_of({"model.init": "twin"}, "model.weights.rgb")
    assert "MSRA" in setting_of({"model.init": "msra"}, "model.weights.rgb")
    assert "no file" in setting_of({"model.init": "weights"}, "model.weights.rgb")
    assert setting_of({}, "train.iterations") == "?"


def test_the_protocol_sets_tripnets_start_beside_the_prototypes():
    from types import SimpleNamespace

    from trip_exp.report.html import TRIPNET_START, protocol

    def row(key, **params):
        return SimpleNamespace(key=key, run=SimpleNamespace(data=SimpleNamespace(params=params)))

    colour = {"model.weights.rgb": "data/pretrained/rgb.pt"}
    fcn = row("none-rgb", **colour, **{"optimiser.name": "adam", "optimiser.lr": "0.0001"})
    tripnet = row("tripnet", **{"model.weights.tripnet": "data/pretrained/tripnet-rgb.pt"})
    lines = {line["label"]: line for line in protocol([fcn, tripnet])}
    assert lines["TripNet's net"]["paper"] == TRIPNET_START
    assert lines["TripNet's net"]["ours"] == "data/pretrained/tripnet-rgb.pt"
    assert lines["Colour stream's net"]["ours"] == "data/pretrained/rgb.pt"  # the FCN's
    assert lines["Optimiser, base rate"]["ours"] == "adam, lr 0.0001"
    assert "TripNet's net" not in {line["label"] for line in protocol([fcn])}


def test_provenance_names_each_starting_net_once_by_file():
    """Two files, two lines, whatever their keys; the same file in several runs, one line."""
    from types import SimpleNamespace

    from trip_exp.report.html import starting_nets

    def run(path, digest, key="rgb"):
        tags = {f"weights.{key}": path, f"weights_digest.{key}": digest, "seed": "0"}
        return SimpleNamespace(data=SimpleNamespace(tags=tags))

    runs = [run("data/pretrained/rgb.pt", "aa"), run("data/pretrained/rgb.pt", "aa")]
    runs.append(run("data/pretrained/tripnet-rgb.pt", "bb", key="tripnet"))
    assert starting_nets(runs) == [("rgb.pt", "aa"), ("tripnet-rgb.pt", "bb")]


def test_the_training_figure_smooths_long_runs_and_still_draws_short_ones():
    from trip_exp.report.figures import running_mean

    assert len(running_mean(list(range(600)), 25)) == 576  # a cpu fold: 25-iteration mean
    short = running_mean([0.5, 0.4, 0.45, 0.3, 0.35, 0.2], 25)  # a smoke fold: 6 iterations
    assert len(short) == 6 and short[0] == 0.5
