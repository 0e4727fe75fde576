"""Sweeps on a real Slurm (the one-node cluster of scripts/local_slurm.sh): jobs submitted by
`hydra/launcher=local_slurm` end FINISHED with their Slurm job on every run; a job requeued
mid-fold continues its run, keeping its finished folds, with the numbers of an uninterrupted
job; a job whose node dies is ended KILLED, then finishes once it is requeued.

    python -m pytest -m slow tests/test_slurm.py   # as root: starts the cluster if needed
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from mlflow.tracking import MlflowClient

from trip_exp.config import PROJECT_ROOT

pytestmark = pytest.mark.slow

SLURM_CONF = Path(os.environ.get("TRIP_EXP_SLURM_DIR", "/tmp/trip_exp-slurm")) / "slurm.conf"
EXPERIMENT = "trip_exp-smoke-synthetic"
JOB = ("profile=smoke", "train.threads=1", "hydra/launcher=local_slurm")
LONG = ("train.iterations=200", "train.val_every=50")  # a few seconds a fold


CALL_S = 30  # the longest one Slurm command may take here before the test fails with its logs
CLUSTER_S = 180  # scripts/local_slurm.sh start|stop


def seen(log: Path | None = None) -> str:
    """What the test saw: the sweep's output and the daemons' logs, their last lines."""
    parts = [] if log is None else [f"--- {log.name}\n{log.read_text()[-3000:]}"]
    for name in ("slurmctld.log", "slurmd.log"):
        path = SLURM_CONF.parent / "log" / name
        if path.exists():
            parts.append(f"--- {name}\n{path.read_text()[-1500:]}")
    return "\n".join(parts)


def slurm_up() -> bool:
    env = {**os.environ, "SLURM_CONF": str(SLURM_CONF)}
    try:
        ping = subprocess.run(
            ["scontrol", "ping"], env=env, capture_output=True, text=True, timeout=CALL_S
        )
    except subprocess.TimeoutExpired:
        return False
    return ping.returncode == 0 and "UP" in ping.stdout


def cluster(action: str) -> None:
    """scripts/local_slurm.sh ACTION, bounded in time; a failure says what the daemons logged."""
    script = PROJECT_ROOT / "scripts" / "local_slurm.sh"
    try:
        done = subprocess.run([script, action], capture_output=True, text=True, timeout=CLUSTER_S)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"local_slurm.sh {action} took over {CLUSTER_S} s\n{seen()}") from None
    assert done.returncode == 0, f"local_slurm.sh {action}: {done.stderr[-1000:]}\n{seen()}"


@pytest.fixture(scope="module")
def slurm():
    """SLURM_CONF of a running cluster: the script's, started here when we may."""
    up = shutil.which("scontrol") and slurm_up()
    if not up and os.geteuid() == 0:
        cluster("start")
        up = slurm_up()
    if not up:
        pytest.skip("no Slurm: run `sudo scripts/local_slurm.sh start` first")
    os.environ["SLURM_CONF"] = str(SLURM_CONF)
    yield str(SLURM_CONF)
    for proc in SWEEPS:  # a failed test's sweep, still waiting for its jobs
        if proc.poll() is None:
            proc.kill()
    subprocess.run(["scancel", "--user", "root"], capture_output=True, timeout=CALL_S)


SWEEPS: list[subprocess.Popen] = []


def scontrol(*args: str) -> str:
    try:
        done = subprocess.run(["scontrol", *args], capture_output=True, text=True, timeout=CALL_S)
    except subprocess.TimeoutExpired:
        return ""  # a controller that does not answer: the caller's deadline reports it
    return done.stdout


def job_field(job: str, name: str) -> str:
    fields = dict(f.split("=", 1) for f in scontrol("show", "job", "-o", job).split() if "=" in f)
    return fields.get(name, "")


def sweep(tmp_path: Path, uri: str, *overrides: str, env: dict) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "trip_exp", "-m", *JOB, *overrides, f"tracking.uri={uri}"]
    cmd += [f"hydra.sweep.dir={tmp_path}/multirun"]
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(
        cmd, cwd=PROJECT_ROOT, env={**os.environ, **env}, stdout=log, stderr=subprocess.STDOUT
    )
    SWEEPS.append(proc)
    return proc


def finish(proc: subprocess.Popen, log: Path, timeout: float = 600) -> None:
    """The sweep's exit 0 within `timeout` s, else a failure with what the test saw."""
    try:
        code = proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"the sweep ran over {timeout} s\n{seen(log)}") from None
    assert code == 0, seen(log)


def runs(uri: str):
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    return client.search_runs([exp.experiment_id], max_results=200) if exp else []


def of_level(found, level: str):
    return [r for r in found if r.data.tags.get("level") == level]


def wait_for(what: str, check, timeout: float, log: Path):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            if value := check():
                return value
        except Exception:  # the store is being created
            pass
        time.sleep(0.5)
    raise AssertionError(f"timed out waiting for {what}\n{seen(log)}")


def in_fold_two(uri: str) -> str | None:
    """The Slurm job id once its first fold has finished and its second is training."""
    folds = of_level(runs(uri), "fold")
    done = [r for r in folds if r.info.status == "FINISHED"]
    live = [r for r in folds if r.info.status == "RUNNING"]
    return live[0].data.tags["slurm.job_id"] if len(done) == 1 and live else None


ENDED = {"CANCELLED", "FAILED", "NODE_FAIL", "TIMEOUT", "OUT_OF_MEMORY", "BOOT_FAIL"}


def settled(timeout: float) -> None:
    """Wait until the node has been idle for 5 s on end (its failure no longer pending)."""
    host = SLURM_CONF.read_text().split("NodeName=")[1].split()[0]
    deadline, idle_since = time.time() + timeout, None
    while time.time() < deadline:
        try:
            state = subprocess.run(
                ["sinfo", "-h", "-n", host, "-o", "%T"],
                capture_output=True,
                text=True,
                timeout=CALL_S,
            ).stdout.strip()
        except subprocess.TimeoutExpired:
            state = ""
        if state == "idle":
            idle_since = idle_since or time.time()
            if time.time() - idle_since >= 5:
                return
        else:
            idle_since = None
        time.sleep(0.5)
    raise AssertionError(f"node {host} not idle within {timeout} s\n{seen()}")


def start_now(job: str) -> None:
    """A requeued job waits a while before it may start again; this cluster has no time."""
    wait_for_state = time.time() + 30
    while time.time() < wait_for_state and job_field(job, "JobState") != "PENDING":
        time.sleep(0.3)
    scontrol("update", f"JobId={job}", "StartTime=now")


def uninterrupted(tmp_path: Path, modality: str, env: dict) -> dict[str, float]:
    """The approach's metrics from a job that nothing stopped, outside Slurm."""
    uri = f"sqlite:///{tmp_path}/reference.db"
    cmd = [sys.executable, "-m", "trip_exp", "fusion=none", f"modality={modality}", *JOB[:2]]
    cmd += [*LONG, f"tracking.uri={uri}", f"hydra.run.dir={tmp_path}/reference"]
    done = subprocess.run(cmd, cwd=PROJECT_ROOT, env={**os.environ, **env}, capture_output=True)
    assert done.returncode == 0, done.stderr[-3000:]
    (approach,) = of_level(runs(uri), "approach")
    return approach.data.metrics


def assert_continued(uri: str, attempts: int):
    """One approach run, continued `attempts` times; every floor finished once, and the
    interrupted folds' runs KILLED; the finished fold of attempt 1 kept."""
    found = runs(uri)
    (approach,) = of_level(found, "approach")
    assert approach.info.status == "FINISHED"
    assert approach.data.tags["attempts"] == str(attempts)
    assert approach.data.tags["slurm.restart_count"] == str(attempts - 1)
    folds = of_level(found, "fold")
    finished = [r for r in folds if r.info.status == "FINISHED"]
    assert len({r.data.tags["fold"] for r in finished}) == len(finished) == 4
    assert {r.info.status for r in folds} == {"FINISHED", "KILLED"}
    assert {r.data.tags["slurm.restart_count"] for r in finished} == {"0", str(attempts - 1)}
    return approach


def test_a_smoke_sweep_runs_as_slurm_jobs(tmp_path, slurm, cache):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = sweep(tmp_path, uri, "fusion=none", "modality=rgb,d", env=cache)
    finish(proc, tmp_path / "sweep.log")
    found = [r for r in runs(uri) if r.data.tags.get("level") in ("approach", "fold")]
    assert len(found) == 2 * 5
    assert {r.info.status for r in found} == {"FINISHED"}
    jobs = {r.data.tags["slurm.job_id"] for r in found}
    assert len(jobs) == 2  # each run names the job that computed it
    for r in found:
        assert r.data.tags["slurm.partition"] == "local"
        assert r.data.tags["slurm.array_job_id"]
    assert "sweep: 2 FINISHED" in (tmp_path / "sweep.log").read_text()


def test_a_job_requeued_mid_fold_keeps_its_finished_folds(tmp_path, slurm, cache):
    uri, log = f"sqlite:///{tmp_path}/mlflow.db", tmp_path / "sweep.log"
    proc = sweep(tmp_path, uri, "fusion=none", "modality=hha", *LONG, env=cache)
    job = wait_for("fold 2 to train", lambda: in_fold_two(uri), 300, log)
    scontrol("requeue", job)  # what a preemption with PreemptMode=REQUEUE does
    start_now(job)
    finish(proc, log)
    approach = assert_continued(uri, attempts=2)
    assert approach.data.metrics == uninterrupted(tmp_path, "hha", cache)


def kill_node(job: str) -> None:
    """What a node's power failure does to its part of the cluster: slurmd, the job's step
    daemon and the job's processes all die at once, with no chance to clean up."""
    pidfile = SLURM_CONF.parent / "slurmd.pid"
    victims = [psutil.Process(int(pidfile.read_text()))]
    for p in psutil.process_iter(["name"]):
        try:
            if p.info["name"] == "slurmstepd" or p.environ().get("SLURM_JOB_ID") == job:
                victims.append(p)
        except psutil.Error:
            pass
    for p in victims:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(victims, timeout=10)
    # The node comes back as a replaced machine would: without the dead slurmd's spool (its
    # stale record of the killed job step made Debian's slurmctld 22.05 segfault on return).
    shutil.rmtree(SLURM_CONF.parent / "spool", ignore_errors=True)


def test_a_job_whose_node_died_is_killed_then_requeued(tmp_path, slurm, cache, monkeypatch):
    from trip_exp.tracking.runs import Tracker

    uri, log = f"sqlite:///{tmp_path}/mlflow.db", tmp_path / "sweep.log"
    proc = sweep(tmp_path, uri, "fusion=none", "modality=d", *LONG, env=cache)
    job = wait_for("fold 2 to train", lambda: in_fold_two(uri), 300, log)
    kill_node(job)
    try:
        # Slurm notices after SlurmdTimeout, marks the node down and requeues the job.
        wait_for("Slurm to requeue the job", lambda: job_field(job, "Restarts") == "1", 120, log)
        assert {r.info.status for r in runs(uri)} >= {"RUNNING"}  # nobody closed them
        # Any client of the experiment, here one on a login node, ends them KILLED: their
        # host is another machine, so it asks Slurm about their job.
        monkeypatch.setattr(platform, "node", lambda: "login-node")
        Tracker(uri, EXPERIMENT)
        dead = [r for r in runs(uri) if r.info.status == "KILLED"]
        assert {r.data.tags["level"] for r in dead} == {"approach", "fold"}
        for r in dead:
            assert f"Slurm job {job} was requeued" in r.data.tags["error"]
        assert "RUNNING" not in {r.info.status for r in runs(uri)}
    finally:
        cluster("start")
    # The node is back; a job started on it at once was cancelled "due to node failure" (and
    # Debian's slurmctld 22.05 has been seen to crash on that path): let it settle first.
    settled(30)
    start_now(job)
    # Debian's slurmctld 22.05 has been seen to segfault as the dead node's requeued job
    # starts; restart it from its saved state, as an admin's service manager would.
    deadline, restarts = time.time() + 600, 0
    while proc.poll() is None and time.time() < deadline:
        state = job_field(job, "JobState")
        assert state not in ENDED, f"job {job} ended {state}\n{seen(log)}"
        if not slurm_up():
            restarts += 1
            assert restarts <= 3, f"slurmctld died {restarts} times\n{seen(log)}"
            cluster("start")
            start_now(job)
        time.sleep(2)
    finish(proc, log, timeout=max(1.0, deadline - time.time()))
    assert_continued(uri, attempts=2)
