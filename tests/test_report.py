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
    verdicts = ("supported", "contradicted", "equivalent", "inconclusive", "withheld")
    rows = "\n".join(line for line in claims.splitlines() if line.startswith("| "))  # not the rules
    assert sum(rows.count(f"**{v}**") for v in verdicts) == len(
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
    assert ids == [
        "summary",
        "tables",
        "figures",
        "folds",
        "training",
        "power",
        "protocol",
        "provenance",
    ]
    assert html.index('id="verdicts"') < html.index('id="fig-claims"') < html.index('id="tables"')
    sources = re.findall(r'<img[^>]* src="([^"]+)"', html)
    assert len(sources) >= 5 and all(s.startswith("data:image/png;base64,") for s in sources)
    assert not re.search(r'(src|href)="(https?:)?//', html)  # nothing fetched, no links out
    assert "fusion_beats_single" not in html and "the best fusion approach" in html
    # None HHA's F1: seed mean ± sd / paper, in bold only where it is the column's best
    assert re.search(r"(<b>)?42\.0(</b>)? ± 2\.8 / 46\.2", html)
    assert "<td>Net width (1 = VGG16)</td><td>1.0</td>" in html  # the paper's column
    assert "<td>Data</td><td>trip_dataset</td>" in html
    reports = tracker.client.search_runs([tracker.experiment_id], "tags.level = 'report'")
    for report in reports:  # one per report written
        assert "report.html" in {a.path for a in tracker.client.list_artifacts(report.info.run_id)}


def test_the_protocol_names_what_a_stream_starts_from_without_a_weights_file():
    from trip_exp.report.protocol import setting_of

    assert setting_of({"model.weights.rgb": "a.pt"}, "model.weights.rgb") == "a.pt"
    assert "twin-pretrained" in setting_of({"model.init": "twin"}, "model.weights.rgb")
    assert "MSRA" in setting_of({"model.init": "msra"}, "model.weights.rgb")
    assert "no file" in setting_of({"model.init": "weights"}, "model.weights.rgb")
    assert setting_of({}, "train.iterations") == "?"


def fake_row(table, fusion, modality, params, tags=None, seeds=1, points=1, model=None):
    """A selected row as `select` leaves it: `seeds` runs of one grid point, tagged as the
    pipeline tags them, with `params` logged. `model`: an approach that is a model of its
    own, whose runs are tagged with the fusion it fixes."""
    from types import SimpleNamespace

    from trip_exp.approaches import get
    from trip_exp.report.tables import Row

    folds = "by_floor" if table == "I" else "ground_floor"
    if model is not None:
        fusion = get(model).fixed["fusion"]
    base = {"fusion": fusion, "model": model or "fcn32s_vgg16"}
    base |= {"modality": modality, "folds": folds}
    runs = [
        SimpleNamespace(
            data=SimpleNamespace(params=params, tags=base | {"seed": str(s)} | (tags or {})),
            info=SimpleNamespace(run_id=f"{fusion}{modality}{s}"),
        )
        for s in range(seeds)
    ]
    row = Row(table, model or fusion, modality, {})
    row.seeds, row.run, row.points = runs, runs[0], points
    return row


def test_the_protocol_gives_each_approach_its_own_rate_and_nets():
    """Mid fusion and late proportional ran at 1e-3, the rest at 1e-4: each approach's own
    rate is shown, beside the paper's, not the first row's for all; a setting the same for
    every approach stays one line; TripNet's start is its row's starting nets."""
    from trip_exp.report.protocol import GROUPS, paper_config, protocol

    def params(lr):
        return {"optimiser.name": "adam", "optimiser.lr": lr, "train.iterations": "6"}

    rows = [
        fake_row("I", "none", "rgb", params("0.0001"), {"weights.rgb": "data/p/rgb.pt"}),
        fake_row("I", "mid", "hha", params("0.001"), {"weights.hha": "data/p/hha.pt"}),
        fake_row("I", "late_prop", "d", params("0.001"), {"weights.d": "data/p/d.pt"}),
        fake_row("II", "", "rgb", params("0.0001"), {"weights.tripnet": "x/t.pt"}, model="tripnet"),
    ]
    lines = protocol(rows)

    def line_of(setting, title):
        (line,) = [
            x for x in lines if x["label"].startswith(f"{setting}: ") and title in x["label"]
        ]
        return line

    # the paper's: each row's final run (docs/facts.md section 5), not the paper profile's
    # grid value at our chosen point; unstated for mid RGB-HHA (the grid) and for TripNet
    papers = ("1e-10 (the authors' final run)", "1e-10 or 1e-12 (grid; the final run's not stated)",
              "1e-11 (the authors' final run)", None)  # fmt: skip
    for row, lr, theirs in zip(rows, ("0.0001", "0.001", "0.001", "0.0001"), papers, strict=True):
        line = line_of("Optimiser, base rate", row.title)
        assert line["ours"] == f"adam, lr {lr}"  # its own, not the first row's
        _, paper = paper_config(*(row.run.data.tags[g] for g in GROUPS))
        name = paper["optimiser.name"]
        want = f"{name}, lr not stated" if theirs is None else f"{name}, lr {theirs}"
        assert line["paper"] == want
    same = [line for line in lines if line["label"] == "Iterations per fold"]
    assert [(x["paper"], x["ours"]) for x in same] == [("5000", "6")]  # one line for all
    assert line_of("Starting nets", "TripNet RGB")["ours"] == "tripnet: t.pt"
    assert line_of("Starting nets", "None RGB") == {
        "label": "Starting nets: None RGB",
        "paper": "rgb: nyud-fcn32s-color.caffemodel",
        "ours": "rgb: rgb.pt",
        "same": False,
    }
    assert line_of("Starting nets", "Mid RGB-HHA")["paper"] == (
        "rgb: nyud-fcn32s-color.caffemodel, hha: nyud-fcn32s-hha.caffemodel"
    )
    assert not any("TripNet's net" in x["label"] for x in lines)


def test_the_protocol_says_when_no_grid_ran():
    """A smoke report whose runs name grid=paper but ran one point each does not claim the
    paper's grid; a row whose runs span the grid says how many points."""
    from trip_exp.report.html import grid_named
    from trip_exp.report.protocol import protocol

    one = {"optimiser.lr": "0.001", "grid": "paper"}
    rows = [fake_row("I", "mid", "hha", one), fake_row("I", "none", "hha", one, points=3)]
    grid = {x["label"]: x for x in protocol(rows) if x["label"].startswith("Grid")}
    assert grid["Grid: Mid RGB-HHA"]["paper"] == "16 points"
    assert grid["Grid: Mid RGB-HHA"]["ours"] == "not run: one point"
    assert grid["Grid: None HHA"] == {
        "label": "Grid: None HHA",
        "paper": "4 points",
        "ours": "3 points",  # part of the paper's grid ran
        "same": False,
    }
    assert grid_named(rows[:1], "paper") == "paper, not run: one point per approach"
    assert grid_named(rows, "paper") == "paper"


def test_a_combining_approach_has_no_training_settings_in_the_protocol():
    from trip_exp.report.protocol import COMBINES, protocol

    rows = [fake_row("I", "late_overlay", "hha", {"optimiser.lr": "0.001"})]
    rows.append(fake_row("I", "none", "hha", {"optimiser.lr": "0.001"}))
    lines = {x["label"]: x for x in protocol(rows)}
    assert lines["Starting nets: Late Overl. RGB-HHA"]["ours"] == COMBINES
    assert lines["Starting nets: Late Overl. RGB-HHA"]["same"]
    assert lines["Optimiser, base rate"]["ours"] == "?, lr 0.001"  # None HHA's alone
    assert lines["Grid"]["paper"] == "4 points"  # the same for both: one line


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


# --- rows by identity, never by time -------------------------------------------------------------


def fake_run(fusion, modality, val_loss, params=None, seed=0, start=0, run_id="r", **extra):
    """An approach run as `select` reads it, without a store; `extra`: more tags."""
    from types import SimpleNamespace

    tags = {"fusion": fusion, "modality": modality, "model": "fcn32s_vgg16", "seed": str(seed)}
    tags |= {"folds": "by_floor", UNIT_TAG: "percent"} | extra
    metrics = {"val_loss": val_loss, "f1": 40.0}
    return SimpleNamespace(
        data=SimpleNamespace(tags=tags, params=dict(params or {}), metrics=metrics),
        info=SimpleNamespace(run_id=run_id, start_time=start, run_name=f"{fusion}-{modality}"),
    )


def selected(row_of, runs):
    """The run ids `select` gives a fresh row, for the runs in this order and reversed."""
    from trip_exp.report.tables import select

    out = []
    for order in (runs, runs[::-1]):
        row = row_of()
        select([row], order)
        out.append([r.info.run_id for r in row.seeds])
    assert out[0] == out[1], "the store's order chose the row"
    return out[0]


def test_a_newer_run_of_a_combining_approachs_grid_does_not_take_the_row(monkeypatch):
    """Late overlay's validation loss is its sources', so a grid over one of its `fusion.*`
    keys ties exactly: the registered setting keeps the row, however new the other run is."""
    from trip_exp.report import tables

    def swept(fusion):  # a grid that sweeps fusion.combine: its values are one row's points
        return {"fusion.combine": "probabilities"}, frozenset({"fusion.combine"})

    monkeypatch.setattr(tables, "fusion_defaults", swept)
    runs = [
        fake_run("late_overlay", "hha", 0.2, {"fusion.combine": "probabilities"}, run_id="reg"),
        fake_run("late_overlay", "hha", 0.2, {"fusion.combine": "scores"}, start=9, run_id="new"),
        fake_run("late_overlay", "hha", 0.2, {"fusion.combine": "max"}, start=8, run_id="max"),
    ]
    paper = {m: 1.0 for m in METRICS}
    assert selected(lambda: tables.Row("I", "late_overlay", "hha", dict(paper)), runs) == ["reg"]


def test_equal_losses_pick_a_point_by_its_settings_and_a_seed_by_a_stable_key():
    """Never by time: of two points with the same mean loss, the one whose sorted settings
    come first; of two finished runs of one seed, the lower resume key, then run id."""
    from trip_exp.report.tables import Row

    paper = {m: 1.0 for m in METRICS}
    runs = [
        fake_run("none", "hha", 0.2, {"optimiser.lr": "2"}, start=9, run_id="lr2"),
        fake_run("none", "hha", 0.2, {"optimiser.lr": "1"}, start=1, run_id="lr1"),
    ]
    assert selected(lambda: Row("I", "none", "hha", dict(paper)), runs) == ["lr1"]
    twice = [
        fake_run("none", "hha", 0.2, start=5, run_id="b", resume_key="k1"),
        fake_run("none", "hha", 0.2, start=9, run_id="a", resume_key="k2"),  # newer, lower id
        fake_run("none", "hha", 0.2, seed=1, start=3, run_id="d", resume_key="k1"),
        fake_run("none", "hha", 0.2, seed=1, start=2, run_id="c", resume_key="k1"),
    ]
    assert selected(lambda: Row("I", "none", "hha", dict(paper)), twice) == ["b", "c"]


def test_an_exploratory_row_never_takes_the_bold_from_the_papers_rows():
    """Bold is the best of ours among the paper's rows only: a variant with a higher F1 is
    shown, not bold, and leaves the paper's best bold."""
    from trip_exp.report.tables import Row, latex, markdown

    paper = {m: 50.0 for m in METRICS}
    nan = {m: float("nan") for m in METRICS}

    def row(variant, f1, paper):
        r = Row("I", "late_overlay", "hha", dict(paper), variant=variant)
        r.run = fake_run("late_overlay", "hha", 0.2)
        r.run.data.metrics |= dict.fromkeys(METRICS, 30.0) | {"f1": f1}
        return r

    rows = [row((), 40.0, paper), row((("fusion.combine", "max"),), 45.0, nan)]
    assert rows[0].reported and not rows[1].reported
    md = markdown(rows, "t", "h").splitlines()
    (ours,) = [x for x in md if "| RGB-HHA |" in x]
    (extra,) = [x for x in md if "(combine=max)" in x]
    assert "**40.0** / 50.0" in ours and "45.0 / –" in extra and "**45.0**" not in extra
    tex = latex(rows, "c", "l")
    assert "\\textbf{40.0}" in tex and "\\textbf{45.0}" not in tex


def test_a_variant_curve_differs_from_its_papers_row_without_colour(tmp_path):
    """fig_pr_fusion: a variant has its approach's colour, a dash pattern of its own (two
    variants, two patterns) and a label naming its settings, so greyscale tells them apart."""
    from trip_exp.report.figures import figures, line_styles
    from trip_exp.report.tables import Row

    paper = {m: 50.0 for m in METRICS}
    nan = {m: float("nan") for m in METRICS}
    rows = [
        Row("I", "late_overlay", "hha", dict(paper)),
        Row("I", "late_overlay", "hha", dict(nan), variant=(("fusion.combine", "max"),)),
        Row("I", "late_overlay", "hha", dict(nan), variant=(("fusion.combine", "scores"),)),
        Row("I", "mid", "hha", dict(paper)),
    ]
    styles = line_styles(rows, lambda r: r.fusion, lambda r: r.modality == "hha")
    own, first, second, mid = (styles[" ".join(r.label)] for r in rows)
    assert "Late Overl. RGB-HHA (combine=max)" in styles
    assert own[0] == first[0] == second[0] != mid[0]  # the approach's colour
    assert len({str(own[1]), str(first[1]), str(second[1])}) == 3 and own[1] == mid[1] == "--"
    curves = {r.key: fake_curves(0.3 + i / 10) for i, r in enumerate(rows)}
    made = figures(curves, rows, tmp_path)
    assert (tmp_path / "fig_pr_fusion.png").stat().st_size > 1000 and len(made) == 4


def test_the_html_protocol_shows_each_approachs_rate_from_a_store(tmp_path):
    """Two rates in one store (mid fusion at 1e-3, no fusion at 1e-4): the page gives each
    approach its own, not the first row's for all."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "rates")
    adam = {"optimiser.name": "adam"}
    add_run(tracker, "none", "hha", 0.40, val_loss=0.2, lr=0.0001, params=adam)
    add_run(tracker, "mid", "hha", 0.45, val_loss=0.2, lr=0.001, params=adam)
    out = tmp_path / "r"
    assert report_main(["--tracking-uri", uri, "--experiment", "rates", "--out", str(out)]) == 0
    html = (out / "report.html").read_text()
    assert "<td>Optimiser, base rate: None HHA</td>" in html
    assert "<td>Optimiser, base rate: Mid RGB-HHA</td>" in html
    mine = re.findall(
        r"<td>Optimiser, base rate: ([^<]+)</td><td>[^<]*</td><td><b>([^<]+)</b>", html
    )
    assert dict(mine) == {"None HHA": "adam, lr 0.0001", "Mid RGB-HHA": "adam, lr 0.001"}


def test_a_spread_that_rounds_to_nothing_keeps_two_decimals():
    """Table II's HHA row: F1 50.98, 51.05, 50.96 over seeds (sd 0.05) while its precision
    moves by 1.6; "± 0.0" would say the seeds agree exactly."""
    from trip_exp.report.tables import sd_text

    assert sd_text(0.0496) == "0.05" and sd_text(0.0) == "0.00"
    assert sd_text(0.05) == "0.1" and sd_text(1.63) == "1.6"


@pytest.mark.slow  # a whole report with frame statistics: keeps the default run under 5 min
def test_a_reviewer_recomputes_every_interval_from_the_committed_parts(tmp_path):
    """per_seed.csv (each seed's value) and metrics.json's frame part (`<metric>_frame_se`,
    `frame_df`) give back each cell's 95 % interval: mean +- t(Satterthwaite df) SE."""
    import csv
    from dataclasses import replace

    import sim
    from scipy import stats

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "recompute")
    small = replace(sim.FRAME_DOMINATED, frames=(8, 8))  # two folds, with frame statistics
    simulated = sim.simulate(small, {"none-hha": 1.6}, 3, np.random.default_rng(2))
    for seed, folds in enumerate(simulated["none-hha"]):
        run_id = add_run(tracker, "none", "hha", 0.4, val_loss=0.2, seed=seed)
        for name, arrays in folds.folds.items():
            with tracker.run(f"none-hha/{name}", {"fold": name, "level": "fold"}, run_id) as fid:
                np.savez(tmp_path / "frame_stats.npz", **arrays)
                tracker.client.log_artifact(fid, str(tmp_path / "frame_stats.npz"))
    out = tmp_path / "r"
    from trip_exp.report.build import write_report

    write_report(uri, "recompute", out, resamples=200)  # fewer resamples: the test is the sum
    row = json.loads((out / "metrics.json").read_text())["table1"]["none-hha"]
    with (out / "per_seed.csv").open() as f:
        seeds = [r for r in csv.DictReader(f) if r["approach"] == "none-hha"]
    checked = 0
    for metric in ("precision", "recall", "f1", "trip_iou"):
        values = np.array([float(r["value"]) for r in seeds if r["metric"] == metric])
        a, b, n = values.var(ddof=1) / len(values), row[f"{metric}_frame_se"] ** 2, len(values)
        df = (a + b) ** 2 / (a**2 / (n - 1) + (b**2 / row["frame_df"] if b else 0.0))
        half = stats.t.ppf(0.975, df) * np.sqrt(a + b)
        low, high = max(values.mean() - half, 0.0), min(values.mean() + half, 100.0)
        assert row[f"{metric}_ci95_low"] == pytest.approx(low, abs=0.011), metric
        assert row[f"{metric}_ci95_high"] == pytest.approx(high, abs=0.011), metric
        checked += 1
    assert checked == 4 and row["frame_df"] >= 1
