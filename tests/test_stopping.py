"""Ctrl-C and SIGTERM stop a joblib sweep, and a `dvc repro` running one: every process it
started is gone within seconds, its runs end KILLED, no receipt is written and no /dev/shm
entry of it is left behind."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from mlflow.tracking import MlflowClient

from trip_exp.config import PROJECT_ROOT

EXPERIMENT = "trip_exp-smoke-synthetic"
SWEEP = (
    "-m",
    "fusion=none",
    "modality=rgb,hha",
    "profile=smoke",
    "hydra/launcher=joblib",
    "hydra.launcher.n_jobs=2",
    "train.threads=1",
    "train.iterations=100000",
)


def runs(uri: str, level: str | None = None):
    try:
        client = MlflowClient(uri)
        exp = client.get_experiment_by_name(EXPERIMENT)
        found = client.search_runs([exp.experiment_id], max_results=100) if exp else []
    except Exception:  # the store is still being created
        return []
    return [r for r in found if level is None or r.data.tags.get("level") == level]


def session_processes(sid: int) -> list[psutil.Process]:
    alive = []
    for p in psutil.process_iter():
        try:
            if os.getsid(p.pid) == sid and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except (OSError, psutil.Error):
            pass
    return alive


def start(cmd: list[str], cwd: Path, env: dict, uri: str, log: Path) -> subprocess.Popen:
    """`cmd` in a session of its own (like a terminal's job), once both jobs are training."""
    proc = subprocess.Popen(
        cmd,
        cwd=cwd,
        env={**os.environ, **env},
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if len([r for r in runs(uri, "fold") if r.info.status == "RUNNING"]) == 2:
            time.sleep(2.0)  # well inside the training loops
            return proc
        time.sleep(0.5)
    proc.kill()
    raise AssertionError(f"the sweep's two jobs never trained: {log.read_text()[-3000:]}")


def assert_stopped(proc: subprocess.Popen, code: int, uri: str, log: Path, receipt: Path):
    """Everything `proc` started is gone within 20 s of the signal, and nothing looks done.
    (10 s held alone; in the fast suite, beside the other xdist worker on 2 cores, the sweep
    process was once still ending its runs at 10 s.)"""
    sid = proc.pid
    deadline = time.time() + 20.0
    while time.time() < deadline and session_processes(sid):
        time.sleep(0.2)
    left = session_processes(sid)
    for p in left:
        p.kill()
    assert not left, f"alive 20 s after the signal: {[p.cmdline() for p in left]}"
    assert proc.wait(5) == code, log.read_text()[-3000:]
    assert {r.info.status for r in runs(uri)} == {"KILLED"}, log.read_text()[-3000:]
    assert len(runs(uri, "approach")) == 2
    assert not receipt.exists()
    # Its pid as a whole number: the other xdist worker's entries may hold longer pids.
    assert not [f for f in os.listdir("/dev/shm") if re.search(rf"(?<!\d){sid}(?!\d)", f)]


@pytest.mark.parametrize(
    "how, code",
    [
        pytest.param("ctrl-c", 130, marks=pytest.mark.slow),  # the same path as SIGTERM
        ("sigterm", 143),
    ],
    ids=["ctrl-c to the terminal's job", "SIGTERM to the sweep process"],
)
def test_an_interrupted_joblib_sweep_stops_every_job(tmp_path, cache, how, code):
    uri, log = f"sqlite:///{tmp_path}/mlflow.db", tmp_path / "log"
    receipt = tmp_path / "receipt.json"
    cmd = [sys.executable, "-m", "trip_exp", *SWEEP, f"tracking.uri={uri}"]
    cmd += [f"hydra.sweep.dir={tmp_path}/multirun", f"receipt={receipt}"]
    proc = start(cmd, PROJECT_ROOT, cache, uri, log)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal does: the whole job gets it
    else:
        proc.send_signal(signal.SIGTERM)
    assert_stopped(proc, code, uri, log, receipt)
    # A worker loky killed while it was ending its runs (it kills every worker once one
    # exits) wrote no status file, under load possibly neither; the sweep process ended
    # their runs KILLED instead (assert_stopped). A status that was written says KILLED.
    statuses = [json.loads(p.read_text()) for p in tmp_path.glob("multirun/*/trip_exp_status.json")]
    assert {s["status"] for s in statuses} <= {"KILLED"}
    assert "no receipt" in log.read_text()


@pytest.mark.slow
def test_the_workers_of_a_killed_sweep_follow_it(tmp_path, cache):
    """SIGKILL leaves the sweep no chance to clean up; its workers still stop (their runs stay
    RUNNING: nothing was left to end them)."""
    uri, log = f"sqlite:///{tmp_path}/mlflow.db", tmp_path / "log"
    cmd = [sys.executable, "-m", "trip_exp", *SWEEP, f"tracking.uri={uri}"]
    proc = start(cmd + [f"hydra.sweep.dir={tmp_path}/multirun"], PROJECT_ROOT, cache, uri, log)
    proc.kill()
    deadline = time.time() + 10.0
    while time.time() < deadline and session_processes(proc.pid):
        time.sleep(0.2)
    left = [(p, command_of(p)) for p in session_processes(proc.pid)]
    for p, _ in left:
        p.kill()
    # The multiprocessing resource tracker outlives the workers by design; a process that
    # ended while being listed (no command line any more) is gone too.
    assert not [c for _, c in left if c is not None and "resource_tracker" not in c]


def command_of(p: psutil.Process) -> str | None:
    try:
        return " ".join(p.cmdline())
    except psutil.Error:  # ended (or a zombie) meanwhile
        return None


@pytest.mark.slow
@pytest.mark.parametrize("how, code", [("ctrl-c", 255), ("sigterm", -signal.SIGTERM)])
def test_an_interrupted_dvc_repro_stops_its_sweep(tmp_path, cache, how, code):
    repo, uri = tmp_path / "repo", f"sqlite:///{tmp_path}/mlflow.db"
    repo.mkdir()
    receipt = repo / "receipt.json"
    stage = " ".join([sys.executable, "-m", "trip_exp", *SWEEP, f"tracking.uri={uri}"])
    stage += f" hydra.sweep.dir={tmp_path}/multirun receipt={receipt}"
    (repo / "dvc.yaml").write_text(
        f"stages:\n  sweep:\n    cmd: {stage}\n    outs:\n      - receipt.json:\n"
        "          cache: false\n"
    )
    for cmd in (["git", "init", "-q"], [sys.executable, "-m", "dvc", "init", "-q"]):
        subprocess.run(cmd, cwd=repo, check=True, capture_output=True)
    log = tmp_path / "log"
    proc = start([sys.executable, "-m", "dvc", "repro"], repo, cache, uri, log)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGTERM)  # dvc dies; the stage's sweep follows it
    assert_stopped(proc, code, uri, log, receipt)


def test_runs_whose_process_is_gone_are_ended_killed_by_the_next_tracker(tmp_path):
    """Same host, dead pid (SIGKILL, the OOM killer): KILLED with a reason; a live one stays."""
    import platform

    from trip_exp.tracking.runs import Tracker

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    gone = subprocess.Popen(["true"])
    gone.wait()
    tracker = Tracker(uri, "exp")
    host = platform.node()
    dead = tracker.client.create_run(
        tracker.experiment_id, tags={"host": host, "pid": str(gone.pid)}
    ).info.run_id
    alive = tracker.client.create_run(
        tracker.experiment_id, tags={"host": host, "pid": str(os.getppid())}
    ).info.run_id
    elsewhere = tracker.client.create_run(
        tracker.experiment_id, tags={"host": "another-host", "pid": str(gone.pid)}
    ).info.run_id
    Tracker(uri, "exp")
    status = {r: tracker.client.get_run(r) for r in (dead, alive, elsewhere)}
    assert status[dead].info.status == "KILLED"
    assert "process ended" in status[dead].data.tags["error"]
    assert status[alive].info.status == "RUNNING"
    assert status[elsewhere].info.status == "RUNNING"


FAKE_SCONTROL = """#!/bin/sh
# scontrol show job -o ID, as Slurm answers for the jobs of the test
case $4 in
101) echo "JobId=101 JobName=x JobState=NODE_FAIL Reason=NodeDown Restarts=0" ;;
102) echo "JobId=102 JobName=x JobState=RUNNING Reason=None Restarts=0" ;;
103) echo "JobId=103 JobName=x JobState=RUNNING Reason=None Restarts=1" ;;
*) echo "slurm_load_jobs error: Invalid job id specified" >&2; exit 1 ;;
esac
"""


@pytest.mark.parametrize("slurm", [True, False], ids=["Slurm answers", "no Slurm here"])
def test_runs_of_a_dead_slurm_job_elsewhere_are_ended_killed(tmp_path, monkeypatch, slurm):
    """Another node's runs: KILLED when Slurm says their job died with its node (NODE_FAIL),
    was requeued since the run started, or is gone; left RUNNING while the job runs, and
    whenever no Slurm can be asked."""
    from trip_exp.tracking.runs import Tracker

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    if slurm:
        (bin_dir / "scontrol").write_text(FAKE_SCONTROL)
        (bin_dir / "scontrol").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:/nonexistent" if not slurm else f"{bin_dir}")
    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "exp")

    def job_run(job: str, restarts: str = "0") -> str:
        tags = {"host": "node7", "pid": "4242", "slurm.job_id": job}
        return tracker.client.create_run(
            tracker.experiment_id, tags=tags | {"slurm.restart_count": restarts}
        ).info.run_id

    runs = {"node died": job_run("101"), "running": job_run("102"), "requeued": job_run("103")}
    runs |= {"this attempt": job_run("103", "1"), "gone": job_run("104")}
    Tracker(tracker.uri, "exp")
    got = {what: tracker.client.get_run(r) for what, r in runs.items()}
    status = {what: r.info.status for what, r in got.items()}
    if not slurm:
        assert set(status.values()) == {"RUNNING"}
        return
    assert status == {
        "node died": "KILLED",
        "running": "RUNNING",
        "requeued": "KILLED",
        "this attempt": "RUNNING",
        "gone": "KILLED",
    }
    assert "Slurm job 101 is NODE_FAIL" in got["node died"].data.tags["error"]
    assert "job 103 was requeued" in got["requeued"].data.tags["error"]


RESUMED = (
    "fusion=none",
    "modality=rgb",
    "profile=smoke",
    "train.threads=1",
    "train.iterations=60",
    "train.val_every=20",
)


def test_a_stopped_approach_continues_its_run_keeping_its_finished_folds(
    tmp_path, cache, monkeypatch, capsys
):
    """A stop in fold 2 (SIGTERM from a preemption, `scancel` or a requeue, raised in the job
    as `Killed`) ends the runs KILLED. The same job again continues that run: fold 1 is not
    trained again, the interrupted fold is trained anew, and the approach's numbers are those
    of its four finished folds."""
    from hydra import compose, initialize_config_dir

    from trip_exp.app import experiment
    from trip_exp.app.stopping import Killed
    from trip_exp.config import CONF_DIR
    from trip_exp.scoring.metrics import average, in_percent, operating_points, scores_of
    from trip_exp.tracking.fold_runs import point_metrics

    monkeypatch.setenv("TRIP_EXP_DATA", cache["TRIP_EXP_DATA"])
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[*RESUMED, f"tracking.uri={uri}"])
    real, folds_started = experiment.run_fold, []

    def stopped_in_fold_two(*args, **kwargs):
        folds_started.append(1)
        if len(folds_started) == 2:
            raise Killed(signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(experiment, "run_fold", stopped_in_fold_two)
    with pytest.raises(Killed):
        experiment.run(cfg, progress=False)
    (first,) = runs(uri, "approach")
    assert first.info.status == "KILLED"  # every run it had open ends KILLED
    assert sorted(r.info.status for r in runs(uri, "fold")) == ["FINISHED", "KILLED"]
    done_before = {
        r.data.tags["fold"]: r.info.run_id for r in runs(uri, "fold") if r.info.status == "FINISHED"
    }
    # The dry run says which run the job continues and which fold it keeps.
    from trip_exp.app.plan import job_plan

    lines, _, verdict = job_plan(cfg, set())
    (kept,) = done_before
    assert (
        verdict == "run"
        and f"continues run {first.info.run_id[:8]}, which ended KILLED" in (lines[0])
    )
    assert lines[0].endswith(f"keeps fold(s) {kept}") and " 3 fold(s) x " in lines[1]

    monkeypatch.setattr(experiment, "run_fold", real)
    capsys.readouterr()
    outcome = experiment.run(cfg, progress=False)
    out = capsys.readouterr().out
    assert outcome.status == "FINISHED" and outcome.run_id == first.info.run_id
    assert f"continuing run {first.info.run_id}, which ended KILLED" in out
    assert out.count("kept, finished before as run") == 1
    # the kept fold's line names the seed, which parallel jobs of one approach differ by
    assert re.search(rf"none-rgb seed {cfg.seed} fold \d/4 {kept}: kept", out), out
    (approach,) = runs(uri, "approach")
    assert approach.info.status == "FINISHED"
    assert approach.data.tags["attempts"] == "2" and "error" not in approach.data.tags
    folds = runs(uri, "fold")
    finished = {r.data.tags["fold"]: r for r in folds if r.info.status == "FINISHED"}
    assert len(finished) == 4 and len(folds) == 5  # the interrupted fold's run stays KILLED
    assert [r.info.status for r in folds].count("KILLED") == 1
    for fold, run_id in done_before.items():
        assert finished[fold].info.run_id == run_id  # kept, not trained again
    client = MlflowClient(uri)
    curves = []
    for r in sorted(finished.values(), key=lambda r: r.info.start_time):  # the folds' order
        path = client.download_artifacts(r.info.run_id, "frame_stats.npz", str(tmp_path))
        with np.load(path) as saved:
            curves.append(scores_of({k: saved[k] for k in saved.files if k != "frames"}).curves())
    expected = in_percent(point_metrics(operating_points(average(curves))))
    assert {k: approach.data.metrics[k] for k in expected} == expected
