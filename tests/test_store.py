"""The shipped MLflow store (`python -m trip_exp.tools.store`): packed without the test
predictions, opened from another folder with every artifact still readable, and holding every
run that `results/` names, FINISHED."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
from helpers import run_app
from mlflow import MlflowClient

from trip_exp.config import PROJECT_ROOT
from trip_exp.tools import store


def test_a_packed_store_opens_from_another_folder(tmp_path, cache):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    job = run_app("fusion=none", "modality=rgb", "profile=smoke", "folds=ground_floor",
                  f"tracking.uri={uri}", env=cache)  # fmt: skip
    assert job.returncode == 0, job.stderr[-2000:]
    sizes = store.pack(uri, tmp_path / "packed")
    assert sizes["sqlite"] > 0 and sizes["artifacts"] > 0
    moved = shutil.move(tmp_path / "packed", tmp_path / "elsewhere" / "clone")  # a new clone
    shutil.rmtree(tmp_path / "mlartifacts")  # nothing of the old location is left
    opened = store.open_copy(moved, tmp_path / "work")
    client = MlflowClient(opened)
    runs = client.search_runs(
        [client.get_experiment_by_name("trip_exp-smoke-synthetic").experiment_id]
    )
    fold = next(r for r in runs if r.data.tags.get("level") == "fold")
    names = {a.path for a in client.list_artifacts(fold.info.run_id)}
    assert "frame_stats.npz" in names and "pr_curve.png" in names
    assert "predictions.npz" not in names  # left out: the bulk of a store
    got = client.download_artifacts(fold.info.run_id, "curves.csv", str(tmp_path / "dl"))
    assert open(got).readline().startswith("threshold")
    # packing the opened copy into the folder its runs read from would delete their artifacts
    with pytest.raises(store.StoreError, match="a copy `open` made"):
        store.pack(opened, Path(moved))
    assert (Path(moved) / "artifacts").is_dir() and Path(got).is_file()


def test_every_run_results_names_is_finished_in_the_shipped_store(tmp_path):
    uri = store.open_copy(work=tmp_path / "work")  # not the project's .cache/
    client = MlflowClient(uri)
    named = set()
    for receipt in (PROJECT_ROOT / "results" / "runs").glob("*.json"):
        named |= {j["run_id"] for j in json.loads(receipt.read_text())["jobs"] if j.get("run_id")}
    for table in ("table1.csv", "table2.csv"):
        with open(PROJECT_ROOT / "results" / table) as f:
            named |= {row["run_id"] for row in csv.DictReader(f) if row["run_id"]}
    assert named
    status = {rid: client.get_run(rid).info.status for rid in named}
    assert set(status.values()) == {"FINISHED"}, status


def test_open_links_to_the_committed_experiments_training_runs(tmp_path):
    uri = store.open_copy(work=tmp_path / "work")
    experiment = MlflowClient(uri).get_experiment_by_name("dvc-cpu").experiment_id
    want = f"http://127.0.0.1:5000/#/experiments/{experiment}/runs?workflowType=machine_learning"
    assert store.runs_page(uri) == want  # MLflow 3's UI opens on its GenAI view otherwise
    assert store.runs_page(uri, "no-such-experiment") == "http://127.0.0.1:5000/"
    # new runs of the copy (a report rebuilt from it) write beside it, not into results/
    beside = (tmp_path / "work" / "artifacts").resolve().as_uri()
    locations = [e.artifact_location for e in MlflowClient(uri).search_experiments()]
    assert locations and all(x.startswith(beside) for x in locations), locations
