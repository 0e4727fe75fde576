"""The harness end to end on the smoke profile: a multirun's MLflow run tree, resume, sweeps,
parallel jobs on a fresh store, FAILED and KILLED runs, and an MLflow server."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from helpers import run_app as app
from helpers import start_app, start_mlflow, stop_mlflow
from mlflow.tracking import MlflowClient

from trip_exp.config import PROJECT_ROOT
from trip_exp.tracking.runs import TRAIN_LOSS, VAL_LOSS

METRICS = ("precision", "recall", "f1", "trip_iou", "trip_obj_det")
EXPERIMENT = "trip_exp-smoke-synthetic"


def runs_of(uri, level=None):
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], max_results=1000) if exp else []
    return [r for r in runs if level is None or r.data.tags.get("level") == level]


@pytest.fixture(scope="session")
def tree(tmp_path_factory, cache):
    """A multirun's run tree, once for the session: two fusions of HHA, late overlay's
    single-modality nets made first (the 8 approaches: the slow joblib test below)."""
    tmp = tmp_path_factory.mktemp("tree")
    uri = f"sqlite:///{tmp}/mlflow.db"
    args = [
        "-m",
        "fusion=late_overlay,early",
        "modality=hha",
        "profile=smoke",
        f"tracking.uri={uri}",
        f"hydra.sweep.dir={tmp}/multirun",
    ]
    start = time.perf_counter()
    proc = app(*args, env=cache)
    return SimpleNamespace(uri=uri, args=args, proc=proc, seconds=time.perf_counter() - start)


def test_multirun_builds_the_run_tree(tree):
    assert tree.proc.returncode == 0, tree.proc.stderr[-3000:]
    assert "sweep: 2 FINISHED" in tree.proc.stdout
    # The sweep ends with its approaches side by side, the runs it added, and the UI link.
    table = tree.proc.stdout.split("sweep: 2 FINISHED", 1)[1]
    assert "F1 % [95 % interval, quick: 200 resamples]" in table
    assert "everything-is-trip predictor" in table
    assert "Early RGB-HHA" in table and "added by the sweep: none-" in table
    assert "browse: mlflow ui" in table
    client = MlflowClient(tree.uri)
    approaches = runs_of(tree.uri, "approach")
    fused = [r for r in approaches if r.data.tags["fusion"] != "none"]
    assert sorted((r.data.tags["fusion"], r.data.tags["modality"]) for r in fused) == [
        ("early", "hha"),
        ("late_overlay", "hha"),
    ]
    # late overlay ran its single-modality inputs first: colour and HHA
    singles = sorted(r.data.tags["modality"] for r in approaches if r.data.tags["fusion"] == "none")
    assert singles == ["hha", "rgb"]
    for run in approaches:
        assert run.info.status == "FINISHED"
        assert set(METRICS) <= set(run.data.metrics) and "val_loss" in run.data.metrics
        # Percent, as the console and the tables: the trivial predictor's F1 is 8.5 % here.
        assert run.data.tags["metric_unit"] == "percent" and run.data.metrics["trivial_f1"] > 1
        tags = ("mlflow.source.git.commit", "mlflow.source.git.dirty", "data_digest", "seed")
        tags += ("config_hash", "resume_key", "mlflow.source.name", "mlflow.user", "threshold")
        for tag in (*tags, "code_fingerprint"):
            assert run.data.tags[tag], tag
        assert run.data.params["fusion.name"] == run.data.tags["fusion"]
        arts = {a.path for a in client.list_artifacts(run.info.run_id)}
        assert {"config.yaml", "overrides.json", "curves.csv", "pr_curve.png"} <= arts
        assert "iou_vs_obj_det.png" in arts
        folds = client.search_runs(
            [run.info.experiment_id], f"tags.`mlflow.parentRunId` = '{run.info.run_id}'"
        )
        assert len(folds) == 4 and {f.info.status for f in folds} == {"FINISHED"}
        for fold in folds:
            assert set(METRICS) <= set(fold.data.metrics)
            commit = "mlflow.source.git.commit"
            assert fold.data.tags[commit] == run.data.tags[commit]
            arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
            assert {"curves.csv", "pr_curve.png", "iou_vs_obj_det.png", "predictions.npz"} <= arts
            # One chart per metric in MLflow: the fold's other operating points are a table.
            assert "operating_points.json" in arts
            path = client.download_artifacts(fold.info.run_id, "operating_points.json")
            table = json.loads(Path(path).read_text())
            rows = dict(zip(table["columns"], zip(*table["data"], strict=True), strict=True))
            assert rows["point"] == ("max F1", "at 0.5", "everything trip")
            assert rows["recall"][2] == 100.0  # percent
            assert rows["threshold"][1:] == (0.5, 0.0)  # everything trip: the threshold-0 point
            assert rows["f1"][0] == pytest.approx(fold.data.metrics["f1"])
            assert not [k for k in fold.data.metrics if k.startswith("trivial_") or "_at_" in k]
            if run.data.tags["fusion"] != "late_overlay":
                history = client.get_metric_history(fold.info.run_id, VAL_LOSS)
                assert [m.step for m in history] == [3, 6]


@pytest.mark.slow
def test_repeating_the_multirun_adds_no_runs(tree):
    before = len(runs_of(tree.uri))
    proc = app(*tree.args, env={})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "sweep: 2 SKIPPED" in proc.stdout
    assert len(runs_of(tree.uri)) == before


@pytest.mark.slow  # 8 s; the fast suite expands Table I, Table II and early fusion's grid
def test_grid_mid_launches_sixteen_jobs():
    proc = app(
        "+sweep=grid_mid",
        "modality=hha",
        "profile=smoke",
        "dry_run=true",
        "hydra.sweep.dir=/tmp/trip_exp_dry",
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if line.startswith(("run ", "skip "))]
    assert len(lines) == 16 and len(set(lines)) == 16
    # the sweep file chooses its fusion in its defaults list (its point reads from it)
    assert all("+sweep=grid_mid" in line and "modality=hha" in line for line in lines)
    assert "dry run: 16 job(s)" in proc.stdout


@pytest.mark.parametrize(
    ("sweep", "jobs"), [("table1", 11), ("table2", 3), ("grid_early modality=d", 4)]
)
def test_other_sweeps_expand(sweep, jobs):
    name, *extra = sweep.split()
    proc = app(
        f"+sweep={name}",
        *extra,
        "profile=smoke",
        "dry_run=true",
        "hydra.sweep.dir=/tmp/trip_exp_dry",
    )
    assert proc.returncode == 0, proc.stderr
    assert sum(line.startswith(("run ", "skip ")) for line in proc.stdout.splitlines()) == jobs
    if name == "table2":  # its colour and HHA runs are not Table I's: named apart
        assert "none-hha@ground_floor:" in proc.stdout and "tripnet:" in proc.stdout


JOBLIB = ("hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "train.threads=1")


def joblib_sweep(tmp_path, cache, *overrides):
    """A smoke multirun with two parallel joblib jobs on a fresh store."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = app(
        "-m",
        *overrides,
        "profile=smoke",
        *JOBLIB,
        f"tracking.uri={uri}",
        f"hydra.sweep.dir={tmp_path}/multirun",
        env=cache,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return uri, proc


@pytest.mark.slow
def test_two_parallel_jobs_on_a_fresh_store(tmp_path, cache):
    uri, proc = joblib_sweep(tmp_path, cache, "fusion=none", "modality=rgb,d", "train.iterations=2")
    assert "sweep: 2 FINISHED" in proc.stdout
    assert {r.info.status for r in runs_of(uri)} == {"FINISHED"}


@pytest.mark.slow
def test_the_eight_approaches_with_joblib_on_a_fresh_store(tmp_path, cache):
    uri, proc = joblib_sweep(
        tmp_path, cache, "fusion=early,mid,late_overlay,late_prop", "modality=d,hha"
    )
    assert "sweep: 8 FINISHED" in proc.stdout
    assert {r.info.status for r in runs_of(uri)} == {"FINISHED"}
    # The headline command is Table I: its 8 approaches and late overlay's 3 source nets are
    # the 11 rows `+sweep=table1` runs, each at its own chosen point, so all are reused.
    plan = app("+sweep=table1", "profile=smoke", *JOBLIB, "dry_run=true", f"tracking.uri={uri}",
               env=cache)  # fmt: skip
    assert plan.returncode == 0, plan.stderr[-3000:]
    assert "11 job(s), 11 to skip" in plan.stdout, plan.stdout[-3000:]


@pytest.mark.slow  # 12 s: a whole sweep with a failing job
def test_a_failing_job_is_failed_and_the_sweep_goes_on(tmp_path, cache):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    missing = tmp_path / "nope.pt"
    proc = app(
        "-m",
        "fusion=none",
        "modality=rgb",
        f"model.weights.rgb={missing},null",
        "profile=smoke",
        "model.init=weights",
        "train.iterations=2",
        f"tracking.uri={uri}",
        f"hydra.sweep.dir={tmp_path}/multirun",
        env=cache,
    )
    assert "sweep: 1 FAILED, 1 FINISHED" in proc.stdout, proc.stdout + proc.stderr[-2000:]
    assert f"model.weights.rgb: no such file {missing}" in proc.stdout  # listed at the end
    statuses = sorted(r.info.status for r in runs_of(uri, "approach"))
    assert statuses == ["FAILED", "FINISHED"]
    failed = next(r for r in runs_of(uri, "approach") if r.info.status == "FAILED")
    assert "no such file" in failed.data.tags["error"]


def runs_of_safe(uri, level):
    try:
        return runs_of(uri, level)
    except Exception:  # the store may not exist yet
        return []


def start_server(tmp_path):
    return start_mlflow(
        "server",
        "--backend-store-uri",
        f"sqlite:///{tmp_path}/server.db",
        "--artifacts-destination",
        str(tmp_path / "artifacts"),
    )


@pytest.mark.slow  # about 30 s: keeps the default run under 5 min on 2 cores
def test_tracking_server_receives_a_run(tmp_path, cache):
    server, url = start_server(tmp_path)
    try:
        proc = app(
            "tracking=server",
            f"tracking.uri={url}",
            "fusion=none",
            "modality=rgb",
            "profile=smoke",
            "train.iterations=2",
            f"hydra.run.dir={tmp_path}/run",
            env=cache,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs = runs_of(url, "approach")
        assert [r.info.status for r in runs] == ["FINISHED"]
        arts = {a.path for a in MlflowClient(url).list_artifacts(runs[0].info.run_id)}
        assert "pr_curve.png" in arts
    finally:
        stop_mlflow(server)


def test_sqlite_fast_path_finds_what_mlflow_finds(tmp_path):
    """The repeat check reads the sqlite store directly; it must agree with MLflow's search."""
    from trip_exp.tracking.runs import Tracker
    from trip_exp.tracking.sqlite_reader import experiment_exists, finished_approach

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    tracker = Tracker(uri, "exp")
    with tracker.run("old", {"resume_key": "h1", "level": "approach"}):
        pass
    with tracker.run("new", {"resume_key": "h1", "level": "approach"}) as newest:
        pass
    with tracker.run("child", {"resume_key": "h2"}, parent=newest):
        pass
    with pytest.raises(RuntimeError), tracker.run("broken", {"resume_key": "h3"}):
        raise RuntimeError("boom")
    assert finished_approach(uri, "exp", "h1") == (newest, "new")
    assert tracker.finished_run("h1").info.run_id == newest
    assert finished_approach(uri, "exp", "h2") is None  # fold runs are not approaches
    assert finished_approach(uri, "exp", "h3") is None  # FAILED is not finished
    assert experiment_exists(uri, "exp") and not experiment_exists(uri, "other")
    with pytest.raises(LookupError):
        finished_approach("http://127.0.0.1:1", "exp", "h1")


@pytest.mark.slow
def test_a_changed_label_or_training_code_reruns_the_job(tmp_path, cache):
    """Resume reuses a run only for the same config, data and code: one label file changed,
    then one line of training code (in a copy of the project), and the job trains again."""
    import shutil

    import numpy as np
    from scipy.io import loadmat, savemat

    project = tmp_path / "project"
    for name in ("trip_exp", "conf", "sweeps"):
        shutil.copytree(PROJECT_ROOT / name, project / name, symlinks=True)
    twin = tmp_path / "twin"
    make = [sys.executable, "-m", "trip_exp.data", "synth", "--profile", "smoke"]
    subprocess.run([*make, "--out", str(twin), "--no-hha"], cwd=project, check=True)
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    job = ["fusion=none", "modality=rgb", "profile=smoke", f"data.root={twin}"]
    job += [f"tracking.uri={uri}", f"hydra.run.dir={tmp_path}/run"]

    def outcome() -> str:
        proc = subprocess.run(
            [sys.executable, "-m", "trip_exp", *job],
            cwd=project,
            env={**os.environ, **cache},
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        return "skipped" if "already finished as run" in proc.stdout else "trained"

    assert outcome() == "trained"
    assert outcome() == "skipped"
    label = next(twin.glob("*/labels/*_objects.mat"))
    mat = {k: v for k, v in loadmat(label).items() if not k.startswith("__")}
    mat["binary_labels"] = np.where(mat["binary_labels"] > 0, 0, 1).astype(np.uint8)
    savemat(label, mat)
    assert outcome() == "trained"
    assert outcome() == "skipped"
    train = project / "trip_exp" / "training" / "loop.py"
    assert train.is_file(), "the training code moved: name its file here"
    train.write_text(train.read_text() + "\n# one changed line\n")
    assert outcome() == "trained"
    assert len({r.data.tags["resume_key"] for r in runs_of(uri, "approach")}) == 3


@pytest.mark.slow
def test_two_sweeps_started_at_once_on_one_fresh_store(tmp_path, cache):
    """Both sweeps' parents create the same fresh sqlite store at the same moment (MLflow's
    schema migration must not race), in the same folder (the same second): both complete,
    every run once and FINISHED, and each sweep lists its own jobs."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    sweeps = [("fusion=none", "modality=rgb,d"), ("fusion=early", "modality=d,hha")]
    procs = [
        start_app(
            "-m",
            *sweep,
            "profile=smoke",
            *JOBLIB,
            "train.iterations=2",
            f"tracking.uri={uri}",
            # the default sweep folder, relative to the sweeps' shared working folder (not the
            # session's, which `hermetic` would choose): both land in one folder, one second
            "hydra.sweep.dir=multirun/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}",
            env=cache,
            cwd=tmp_path,
            stderr=subprocess.STDOUT,
        )
        for sweep in sweeps
    ]
    outputs = [p.communicate(timeout=600)[0] for p in procs]
    for proc, out in zip(procs, outputs, strict=True):
        assert proc.returncode == 0 and "sweep: 2 FINISHED" in out, out[-3000:]
    approaches = runs_of(uri, "approach")
    names = sorted(r.info.run_name for r in approaches)
    assert names == ["early-d", "early-hha", "none-d", "none-rgb"]
    assert {r.info.status for r in runs_of(uri)} == {"FINISHED"}
    folders = sorted(tmp_path.glob("multirun/*/*"))
    assert len(folders) == 2 and all(
        len(list(f.glob("*/trip_exp_status.json"))) == 2 for f in folders
    )


def test_credentials_in_a_tracking_uri_are_never_logged(tmp_path):
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR
    from trip_exp.tracking.provenance import flat_params, redact
    from trip_exp.tracking.runs import Tracker

    secret = "tracking.uri=http://alice:s3cr3t-token@mlflow.example.org:5000"
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", ["profile=smoke", secret])
    assert redact("http://alice:s3cr3t-token@host/x") == "http://***@host/x"
    assert "tracking.uri" not in flat_params(cfg)  # how it was tracked is no param
    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "exp")
    with tracker.run("r", {}) as run_id:
        tracker.log_provenance(run_id, cfg, [secret], {"git": {"diff": ""}})
    run = tracker.client.get_run(run_id)
    logged = [*run.data.params.values()]
    for name in ("config.yaml", "overrides.json"):
        logged.append(Path(tracker.download(run_id, name, tmp_path)).read_text())
    assert not [text for text in logged if "s3cr3t" in text]
    assert any("***@mlflow.example.org" in text for text in logged)


@pytest.mark.slow
def test_a_tracking_server_killed_mid_run_ends_the_job_in_bounded_time(tmp_path, cache):
    """The server dies while the job trains: the job's next MLflow call gives up within
    tracking.timeout_s (all retries) and exits with one line naming the server."""
    server, url = start_server(tmp_path)
    job = start_app(
        "tracking=server",
        f"tracking.uri={url}",
        "fusion=none",
        "modality=rgb",
        "profile=smoke",
        "train.iterations=200",
        "tracking.timeout_s=20",
        f"hydra.run.dir={tmp_path}/run",
        env=cache,
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not runs_of_safe(url, "fold"):
            time.sleep(0.5)
        assert runs_of_safe(url, "fold"), "the fold run never started"
        os.killpg(server.pid, signal.SIGKILL)
        killed = time.time()
        _, err = job.communicate(timeout=120)
        took = time.time() - killed
    finally:
        job.kill()
        os.killpg(server.pid, signal.SIGKILL)
    assert job.returncode == 2
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and f"tracking server {url} unreachable" in lines[0], err[-2000:]
    assert took < 20 + 30, f"{took:.0f} s after the server died"  # plus one fold's training


FULL_DISK = """
import errno, runpy, sqlite3, sys
from mlflow.store.artifact.local_artifact_repo import LocalArtifactRepository

def full(self, local_file, artifact_path=None):
    raise OSError(errno.ENOSPC, "No space left on device", self.artifact_dir)

LocalArtifactRepository.log_artifact = full
if sys.argv[1] == "store-full-too":
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    def store_full(self, *args, **kwargs):
        raise sqlite3.OperationalError("database or disk is full")

    SqlAlchemyStore.set_tag = SqlAlchemyStore.update_run_info = store_full
sys.argv = ["trip_exp", *sys.argv[2:]]
runpy.run_module("trip_exp", run_name="__main__")
"""


@pytest.mark.parametrize(
    "store",
    [pytest.param(s, marks=pytest.mark.slow) for s in ("writable", "store-full-too")],  # 8 s each
)
def test_a_full_disk_ends_the_runs_failed_or_names_those_left_running(tmp_path, cache, store):
    """Artifacts cannot be written: the runs end FAILED. When the store cannot take the end
    either, the one line lists the runs left RUNNING, and the experiment's next run ends
    them KILLED (their process is gone)."""
    from trip_exp.tracking.runs import Tracker

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            FULL_DISK,
            store,
            "fusion=none",
            "modality=rgb",
            "profile=smoke",
            "model.init=msra",
            f"tracking.uri={uri}",
            f"hydra.run.dir={tmp_path}/run",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, **cache},
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and lines[-1].startswith("error: disk full"), proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr and "error.txt" not in proc.stderr
    runs = runs_of(uri)
    assert runs
    if store == "writable":
        assert {r.info.status for r in runs} == {"FAILED"}
        assert all("No space left" in r.data.tags["error"] for r in runs)
    else:
        assert {r.info.status for r in runs} == {"RUNNING"}
        assert "left RUNNING" in lines[-1]
        assert all(r.info.run_id in lines[-1] for r in runs)
        Tracker(uri, EXPERIMENT)
        assert {r.info.status for r in runs_of(uri)} == {"KILLED"}


@pytest.mark.slow  # 12 s; test_tracking.py and test_provenance.py cover its parts in process
def test_a_run_is_what_mlflow_users_expect(tmp_path, cache):
    """Model-training experiment, MLflow's own source tags and a note, the data as dataset
    inputs with their role, losses logged live (several timestamps), params that vary (fold
    runs: their fold's), counts and thresholds as tags, curves as an MLflow table."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = app(
        "fusion=early",
        "modality=d",
        "profile=smoke",
        "train.iterations=12",
        "train.val_every=3",
        f"tracking.uri={uri}",
        f"hydra.run.dir={tmp_path}/run",
        env=cache,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "trip_obj_det" in proc.stdout and "everything-is-trip predictor" in proc.stdout
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"
    assert exp.tags["mlflow.experiment.primaryMetric.name"] == "f1"
    (run,) = runs_of(uri, "approach")
    tags = run.data.tags
    assert tags["mlflow.source.name"] == "python -m trip_exp"
    assert tags["mlflow.source.type"] == "LOCAL" and tags["mlflow.user"]
    assert len(tags["mlflow.source.git.commit"]) == 40
    assert "Early fusion" in tags["mlflow.note.content"]
    assert 'Table I, row "Early RGB-D"' in tags["mlflow.note.content"]
    params = run.data.params
    assert params["fusion.name"] == "early" and "optimiser.lr" in params
    noise = ("tracking.", "resume", "dry_run", "receipt", "data.cache_dir", "data.height")
    assert not [k for k in params if k.startswith(noise)]
    assert not [k for k in params if k.startswith("fold.")]  # the fold runs' own
    (approach_input,) = run.inputs.dataset_inputs
    assert approach_input.dataset.digest == tags["data_digest"][:16]
    assert {t.value for t in approach_input.tags} == {"cross-validation"}
    tables = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert "curves.json" in tables
    folds = runs_of(uri, "fold")
    assert len(folds) == 4
    for fold in folds:
        assert set(fold.data.params) == {
            "fold.name",
            "fold.test",
            "fold.n_train",
            "fold.n_val",
            "fold.n_test",
        }
        assert fold.data.params["fold.name"] == fold.data.tags["fold"]
        assert {"threshold", "best_iteration"} <= set(fold.data.tags)
        assert not {"n_test", "n_train", "best_iteration", "threshold"} & set(fold.data.metrics)
        roles = {t.value for i in fold.inputs.dataset_inputs for t in i.tags}
        assert roles == {"train", "val", "test"}
        history = client.get_metric_history(fold.info.run_id, VAL_LOSS)
        assert [m.step for m in history] == [3, 6, 9, 12]
        assert len({m.timestamp for m in history}) >= 2  # logged as it trained, not at the end
        assert [m.step for m in client.get_metric_history(fold.info.run_id, TRAIN_LOSS)] == list(
            range(1, 13)
        )
        assert "curves.json" in {a.path for a in client.list_artifacts(fold.info.run_id)}
    table = client.load_table(
        EXPERIMENT and exp.experiment_id, "curves.json", run_ids=[run.info.run_id]
    )
    assert {"threshold", "precision", "recall", "f1", "trip_iou", "trip_obj_det"} <= set(table)
    assert len(table) >= 1000


def test_sweep_progress_counts_the_jobs_done(tmp_path):
    import json

    from trip_exp.app.callbacks import STATUS_FILE
    from trip_exp.progress import SweepProgress

    for i, status in enumerate(["FINISHED", "SKIPPED", "FINISHED"]):
        (tmp_path / str(i)).mkdir()
        (tmp_path / str(i) / STATUS_FILE).write_text(json.dumps({"status": status}))
    line = SweepProgress(tmp_path, 8, STATUS_FILE).line()
    assert line.startswith("sweep: 3/8 jobs done (2 FINISHED, 1 SKIPPED), 0 min in, ETA ~")


def test_a_sweep_whose_jobs_all_reported_but_that_waits_says_why(tmp_path, capsys):
    """A cancelled Slurm job where Slurm has no sacct: every job has reported, one KILLED, and
    the launcher waits on; after three progress lines the sweep says why and what to do."""
    import json

    from trip_exp.app.callbacks import STATUS_FILE
    from trip_exp.progress import STALL_HINT, SweepProgress

    for i, status in enumerate(["FINISHED", "KILLED"]):
        (tmp_path / str(i)).mkdir()
        (tmp_path / str(i) / STATUS_FILE).write_text(json.dumps({"status": status}))
    progress = SweepProgress(tmp_path, 2, STATUS_FILE, every=0.05)
    progress.start()
    time.sleep(0.6)
    progress.stop()
    progress.join(2)
    err = capsys.readouterr().err
    assert err.count(STALL_HINT) == 1 and "2/2 jobs done (1 FINISHED, 1 KILLED)" in err
    assert err.index(STALL_HINT) > err.index("sweep: 2/2") > -1
    (tmp_path / "1" / STATUS_FILE).write_text(json.dumps({"status": "FINISHED"}))
    assert not SweepProgress(tmp_path, 2, STATUS_FILE).ended_with_stops()


def test_the_sweeps_line_waits_for_a_jobs_block_to_end(tmp_path, capsys):
    """A job prints its result block under the sweep's console lock (another process in a
    real sweep, a thread here), and the sweep's own progress line waits for it."""
    import json

    from trip_exp.app.callbacks import STATUS_FILE
    from trip_exp.progress import SweepProgress, console_lock

    (tmp_path / "0").mkdir()
    (tmp_path / "0" / STATUS_FILE).write_text(json.dumps({"status": "FINISHED"}))
    progress = SweepProgress(tmp_path, 2, STATUS_FILE, every=0.02)
    with console_lock(tmp_path):
        progress.start()
        print("block line 1", file=sys.stderr, flush=True)
        time.sleep(0.3)  # the sweep's line is due several times over meanwhile
        print("block line 2", file=sys.stderr, flush=True)
    time.sleep(0.2)
    progress.stop()
    progress.join(2)
    err = capsys.readouterr().err.splitlines()
    assert err[:2] == ["block line 1", "block line 2"] and err[2].startswith("sweep: 1/2")


@pytest.mark.slow
def test_a_job_piped_to_a_file_shows_progress_every_30_s(tmp_path, cache):
    """No terminal: bars become plain lines every 15 s, folds print their job ETA."""
    log = tmp_path / "job.log"
    with open(log, "w") as out:
        job = start_app(
            "fusion=none",
            "modality=rgb",
            "profile=smoke",
            "train.iterations=4000",
            "train.val_every=1000",
            f"tracking.uri=sqlite:///{tmp_path}/mlflow.db",
            f"hydra.run.dir={tmp_path}/run",
            env=cache | {"PYTHONUNBUFFERED": "1"},
            stderr=subprocess.STDOUT,
            stdout_file=out,
        )
        seen, last, gaps = 0, time.monotonic(), []
        deadline = time.monotonic() + 75
        while job.poll() is None and time.monotonic() < deadline:
            time.sleep(1)
            size = log.stat().st_size
            if size > seen:
                seen, now = size, time.monotonic()
                gaps.append(now - last)
                last = now
        job.kill()
        job.wait()
    text = log.read_text()
    assert "\r" not in text and "it/s" in text, text[-2000:]
    assert len(gaps) >= 3 and max(gaps[1:]) <= 31, gaps


@pytest.mark.slow
def test_system_metrics_are_sampled_when_asked(tmp_path):
    """`tracking.system_metrics` (on for profile=paper): MLflow's monitor logs CPU and memory
    use of the approach run every 10 s."""
    from trip_exp.tracking.runs import Tracker

    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "exp")
    with tracker.run("r", {}, system_metrics=True) as run_id:
        time.sleep(12)
    metrics = tracker.client.get_run(run_id).data.metrics
    assert "system/cpu_utilization_percentage" in metrics, sorted(metrics)
    assert "system/system_memory_usage_megabytes" in metrics
