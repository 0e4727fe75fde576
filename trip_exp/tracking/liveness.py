"""Runs left RUNNING by a computation that is gone (SIGKILL, the OOM killer, a node that died,
a Slurm job requeued): found by their host and process, or by asking Slurm about their job,
and ended KILLED with the reason."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

from .sqlite_reader import read_store
from .store import client_for

_RUNNING_SQL = """
SELECT r.run_uuid, r.start_time,
  (SELECT value FROM tags t WHERE t.run_uuid = r.run_uuid AND t.key = 'host'),
  (SELECT value FROM tags t WHERE t.run_uuid = r.run_uuid AND t.key = 'pid'),
  (SELECT value FROM tags t WHERE t.run_uuid = r.run_uuid AND t.key = 'process_start'),
  (SELECT value FROM tags t WHERE t.run_uuid = r.run_uuid AND t.key = 'slurm.job_id'),
  (SELECT value FROM tags t WHERE t.run_uuid = r.run_uuid AND t.key = 'slurm.restart_count')
FROM runs r JOIN experiments e ON e.experiment_id = r.experiment_id
WHERE e.name = ? AND e.lifecycle_stage = 'active' AND r.status = 'RUNNING'
  AND r.lifecycle_stage = 'active'
"""
_RUNNING_TAGS = ("host", "pid", "process_start", "slurm.job_id", "slurm.restart_count")


def _process_gone(pid: int, started_ms: int) -> bool:
    """Whether the process that was `pid` at `started_ms` is gone (its pid free, or taken by
    a process started later)."""
    import psutil

    try:
        proc = psutil.Process(pid)
        return (
            proc.status() == psutil.STATUS_ZOMBIE or proc.create_time() * 1000 > started_ms + 2000
        )
    except psutil.NoSuchProcess:
        return True
    except psutil.Error:
        return False


# Slurm job states in which a job's processes may still be computing.
SLURM_ALIVE = ("RUNNING", "COMPLETING", "SUSPENDED", "STOPPED", "CONFIGURING", "RESIZING")


def slurm_job(job_id: str) -> tuple[str, int] | None:
    """(state, restart count) of a Slurm job from `scontrol`; ("GONE", 0) when Slurm no
    longer knows it; None when there is no Slurm to ask (no `scontrol`, no controller)."""
    try:
        out = subprocess.run(
            ["scontrol", "show", "job", "-o", job_id],
            capture_output=True,
            text=True,
            timeout=20,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return ("GONE", 0) if "Invalid job id" in out.stderr else None
    # An array's first task has the array's id: `show job` then lists every task, one a line.
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith(f"JobId={job_id} ")), "")
    fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
    return fields.get("JobState", "GONE"), int(fields.get("Restarts", "0") or 0)


def _why_dead(row: dict, host: str, slurm: dict) -> str:
    """Why a RUNNING run's computation is gone ("" while it may go on): on this host its
    process is; elsewhere its Slurm job ended, was requeued since (preempted, or its node
    died), or is unknown to Slurm."""
    pid = row["pid"] or ""
    if row["host"] == host and pid.isdigit():
        if int(pid) == os.getpid():
            return ""
        started = int(row["process_start"] or row["started"] or 0)
        gone = _process_gone(int(pid), started)
        return "killed: its process ended without closing the run" if gone else ""
    job = row["slurm.job_id"]
    if not job:
        return ""  # another machine, no scheduler to ask: leave it
    if job not in slurm:
        slurm[job] = slurm_job(job)
    if slurm[job] is None:
        return ""
    state, restarts = slurm[job]
    if restarts > int(row["slurm.restart_count"] or 0):
        return f"killed: its Slurm job {job} was requeued (now {state}) without closing the run"
    if state not in SLURM_ALIVE:
        return f"killed: its Slurm job {job} is {state} without having closed the run"
    return ""


def dead_runs(uri: str, experiment: str) -> dict[str, str]:
    """RUNNING runs of `experiment` whose computation is gone (`_why_dead`), with why: killed
    by SIGKILL or the OOM killer, on a node that died, or stopped before it could end them."""
    try:
        found = read_store(uri, _RUNNING_SQL, (experiment,))
        rows = [dict(zip(("run_id", "started", *_RUNNING_TAGS), r, strict=True)) for r in found]
    except LookupError:  # not a local sqlite store: ask MLflow
        client = client_for(uri)
        exp = client.get_experiment_by_name(experiment)
        if exp is None:
            return {}
        runs = client.search_runs(
            [exp.experiment_id], "attributes.status = 'RUNNING'", max_results=5000
        )
        rows = [
            {"run_id": r.info.run_id, "started": r.info.start_time}
            | {k: r.data.tags.get(k) for k in _RUNNING_TAGS}
            for r in runs
        ]
    host, slurm = platform.node(), {}
    why = {row["run_id"]: _why_dead(row, host, slurm) for row in rows}
    return {run_id: text for run_id, text in why.items() if text}


def close_dead_runs(uri: str, experiment: str) -> int:
    """End `dead_runs` KILLED, with an `error` tag saying why; how many there were."""
    gone = dead_runs(uri, experiment)
    if gone:
        client = client_for(uri)
        for run_id, why in gone.items():
            client.set_tag(run_id, "error", why)
            client.set_terminated(run_id, "KILLED")
        print(
            f"{experiment}: marked {len(gone)} run(s) KILLED whose process or Slurm job is gone",
            file=sys.stderr,
        )
    return len(gone)
