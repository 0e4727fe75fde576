"""In-process unit tests of the run bookkeeping: the run lifecycle (`tracking.runs`), the
store's checks and one-line failures (`tracking.store`), and the dry-run plan (`app.plan`),
without a whole app process."""

from __future__ import annotations

import errno
import signal

import pytest
from helpers import composed

from trip_exp.errors import Killed
from trip_exp.tracking.runs import Tracker
from trip_exp.tracking.store import (
    TrackingError,
    check_store,
    ensure_experiment,
    tracking_failure,
)


@pytest.fixture
def tracker(tmp_path):
    return Tracker(f"sqlite:///{tmp_path}/mlflow.db", "unit")


def status(tracker, run_id):
    return tracker.client.get_run(run_id).info.status


def test_a_run_ends_finished_failed_or_killed(tracker):
    with tracker.run("ok", {"resume_key": "k1"}) as ok:
        pass
    assert status(tracker, ok) == "FINISHED"
    with pytest.raises(ValueError), tracker.run("bad", {}) as bad:
        raise ValueError("model.width must be positive")
    run = tracker.client.get_run(bad)
    assert run.info.status == "FAILED"
    assert run.data.tags["error"] == "ValueError: model.width must be positive"
    assert "error.txt" in {a.path for a in tracker.client.list_artifacts(bad)}
    with pytest.raises(Killed), tracker.run("stopped", {}) as stopped:
        raise Killed(signal.SIGTERM)
    assert status(tracker, stopped) == "KILLED"
    assert tracker.client.get_run(stopped).data.tags["error"] == "Killed: SIGTERM"


def test_a_stopped_run_is_found_and_continued(tracker):
    with tracker.run("first", {"resume_key": "k2", "level": "approach"}) as ok:
        pass
    assert tracker.finished_run("k2").info.run_id == ok
    assert tracker.finished_run("other") is None
    with pytest.raises(Killed), tracker.run("job", {"resume_key": "k3", "level": "approach"}):
        raise Killed(signal.SIGINT)
    stopped = tracker.unfinished_run("k3")
    assert stopped is not None and stopped.info.status == "KILLED"
    with tracker.run("job", {"resume_key": "k3"}, reopen=stopped.info.run_id) as again:
        assert again == stopped.info.run_id
    run = tracker.client.get_run(again)
    assert run.info.status == "FINISHED" and run.data.tags["attempts"] == "2"
    assert "error" not in run.data.tags  # the stop's reason went with the stop


def test_fold_runs_are_children_and_a_fold_is_found_under_its_parent(tracker):
    with tracker.run("approach", {"resume_key": "a"}) as parent:
        with tracker.run("fold", {"resume_key": "f"}, parent=parent) as child:
            pass
    assert [r.info.run_id for r in tracker.children(parent)] == [child]
    assert tracker.finished_run("f", parent).info.run_id == child
    assert tracker.finished_run("f") is None  # a fold run is no approach run


def test_the_experiment_is_created_once(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    assert ensure_experiment(uri, "x") == ensure_experiment(uri, "x")


def test_a_store_that_cannot_be_written_is_one_line(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(TrackingError, match="is not a folder"):
        check_store(f"sqlite:///{tmp_path}/file/mlflow.db")
    check_store(f"sqlite:///{tmp_path}/new/mlflow.db")  # a folder to be made: fine


def test_store_failures_become_one_line_naming_the_store():
    from mlflow.exceptions import MlflowException

    uri = "http://alice:secret@mlflow.example:5000"
    refused = MlflowException("API request to ... failed: Connection refused")
    line = str(tracking_failure(refused, uri))
    assert "unreachable (Connection refused)" in line and "secret" not in line
    full = OSError(errno.ENOSPC, "No space left on device")
    assert str(tracking_failure(full, uri)).startswith("disk full")
    assert tracking_failure(ValueError("a bug"), uri) is None  # ours: a traceback


def test_the_dry_run_plan_of_a_combining_approach_names_its_sources(tmp_path):
    from trip_exp.app.plan import MEASURED, job_plan

    store = f"tracking.uri=sqlite:///{tmp_path}/none.db"  # no store: nothing finished
    cfg = composed("fusion=late_overlay", "modality=hha", "profile=cpu", store, "model.init=msra")
    lines, seconds, verdict = job_plan(cfg, set())
    assert verdict == "run" and seconds > 0
    assert "trains nothing, combines the nets of fusion=none modality=rgb" in lines[0]
    assert any("first runs fusion=none modality=hha" in line for line in lines)
    from trip_exp.pipeline.approach import source_config
    from trip_exp.tracking.provenance import config_hash

    # Another job of the sweep runs them already: counted there, not here.
    planned = {config_hash(source_config(cfg, "none", m)) for m in ("rgb", "hha")}
    lines, seconds, _ = job_plan(cfg, planned)
    assert seconds == MEASURED["cpu"]["job"] and len(lines) == 1  # its own job's cost only


def test_the_dry_run_plan_estimates_from_the_measured_rates(tmp_path):
    from trip_exp.app.plan import MEASURED, job_plan

    store = f"tracking.uri=sqlite:///{tmp_path}/none.db"
    twin = "data.root=data/twin"  # the committed twin: nothing to render first
    cfg = composed("fusion=mid", "modality=d", "profile=cpu", store, "model.init=msra", twin)
    lines, seconds, _ = job_plan(cfg, set())
    training = MEASURED["cpu"]["mid"] * int(cfg.train.iterations) * 4
    assert seconds == pytest.approx(training + MEASURED["cpu"]["job"])
    assert "mid-d: 4 fold(s) x 600 iterations" in lines[0]


@pytest.mark.parametrize("sweep", ["table1", "table2"])
def test_every_smoke_job_and_net_gets_an_estimate(sweep, tmp_path, monkeypatch):
    """On an empty store and cache the dry run estimates every job and pretrained net of a
    smoke sweep from `MEASURED` (nothing says "no measurement", no job "~0 s")."""
    from omegaconf import OmegaConf

    from trip_exp.app.plan import job_plan
    from trip_exp.config import PROJECT_ROOT

    monkeypatch.setenv("TRIP_EXP_DATA", str(tmp_path / "cache"))
    store = f"tracking.uri=sqlite:///{tmp_path}/none.db"
    params = OmegaConf.load(PROJECT_ROOT / "sweeps" / f"{sweep}.yaml").hydra.sweeper.params
    planned: set[str] = set()
    said = []
    for name in str(params["+approach"]).split(","):
        cfg = composed(f"+approach={name}", store, "model.init=twin")
        lines, seconds, _ = job_plan(cfg, planned)
        said += lines
        assert seconds is not None and seconds >= 1, (name, lines)
    assert not any("no measurement" in line or "~0 s" in line for line in said), said
    assert any("pretrains the" in line for line in said)
    assert sum("renders the twin first (20 frames)" in line for line in said) == 1, said
    if sweep == "table2":  # TripNet's own AlexNet, apart from the colour FCN's net
        assert any("pretrains the tripnet-rgb net" in line for line in said), said


def test_the_pretraining_experiment_has_its_own_description_and_metric(tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    ensure_experiment(uri, "dvc-pretrain-cpu")
    ensure_experiment(uri, "dvc-cpu")
    client = MlflowClient(uri)
    pre = client.get_experiment_by_name("dvc-pretrain-cpu").tags
    runs = client.get_experiment_by_name("dvc-cpu").tags
    assert pre["mlflow.experiment.primaryMetric.name"] == "val_miou"
    assert "pretrained" in pre["mlflow.note.content"]
    assert runs["mlflow.experiment.primaryMetric.name"] == "f1"


def test_approach_params_leave_out_unset_checkpoints_and_the_pretraining_recipe():
    from trip_exp.tracking.provenance import flat_params
    from trip_exp.tracking.runs import approach_params

    params = approach_params(flat_params(composed("profile=cpu", "model.weights.rgb=a.pt")))
    assert params["model.weights.rgb"] == "a.pt" and "model.weights.d" not in params
    assert not any(k.startswith("profile.pretrain.") for k in params)
    assert params["model.width"] == "0.0625" and params["seed"] == "0"
