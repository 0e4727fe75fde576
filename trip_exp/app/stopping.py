"""What Ctrl-C and SIGTERM do to a run, a sweep or a `dvc repro` stage: everything it started
stops within seconds, every run it had open ends KILLED, and nothing looks finished.

Hydra's joblib launcher runs the jobs in loky worker processes, which outlive a killed sweep
process and keep training. So the sweep process is the one that stops them: on SIGINT or
SIGTERM it sends SIGTERM to its workers, gives them `GRACE_S` to end their runs KILLED, kills
what is left, ends KILLED any run a killed worker left open (loky kills every worker as soon
as one exits, which can cut another short while it ends its runs) and unwinds: Hydra's
`on_multirun_end` never runs, so no receipt is written, and joblib removes its /dev/shm
folders. A signal that reaches one worker stops the whole sweep the same way. A worker, and
the command of a `dvc repro` stage, also follow their parent: when it dies (even by SIGKILL,
or `dvc repro` by SIGTERM) they get SIGTERM.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import psutil

from trip_exp.errors import Killed  # noqa: F401  raised here, caught everywhere

GRACE_S = 8.0  # for workers to end their runs KILLED; then they are killed
SWEEP_PID = "TRIP_EXP_SWEEP_PID"  # set by the sweep process, inherited by its workers
SHELLS = {"sh", "dash", "bash", "zsh", "fish", "ksh"}


_stopping = False


def _workers() -> list[psutil.Process]:
    """This process's descendants that run jobs (the resource trackers go when we do)."""
    try:
        children = psutil.Process().children(recursive=True)
    except psutil.Error:
        return []
    workers = []
    for p in children:
        try:
            if "resource_tracker" not in " ".join(p.cmdline()):
                workers.append(p)
        except psutil.Error:
            pass
    return workers


def stop_workers(reason: str) -> None:
    """SIGTERM to every worker, `GRACE_S` to end, then SIGKILL."""
    workers = _workers()
    if not workers:
        return
    print(f"{reason}: stopping {len(workers)} worker process(es)", file=sys.stderr, flush=True)
    for p in workers:
        try:
            p.terminate()
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(workers, timeout=GRACE_S)
    for p in alive:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(alive, timeout=2.0)


def _on_signal(signum, frame) -> None:
    global _stopping
    if _stopping:  # the second Ctrl-C, or the workers' echo: the first one is being handled
        return
    _stopping = True
    sweep = os.environ.get(SWEEP_PID)
    if in_worker():  # a worker: the sweep process stops the others
        try:
            os.kill(int(sweep), signal.SIGTERM)
        except OSError:
            pass
    else:
        stop_workers(signal.Signals(signum).name)
        if _tracked is not None:  # a worker killed before it could end its runs
            from trip_exp.tracking.liveness import close_dead_runs

            close_dead_runs(*_tracked)
    raise Killed(signum)


def stop_on_signals() -> None:
    """From here on SIGINT and SIGTERM raise `Killed` (after stopping this process's workers)."""
    global _stopping
    _stopping = False
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _on_signal)


_tracked: tuple[str, str] | None = None  # the sweep's MLflow store and experiment


def mark_sweep_process(uri: str, experiment: str) -> None:
    """This process runs a multirun logging to `experiment`: the jobs it starts know whom to
    tell about a signal, and it knows where their runs are."""
    global _tracked
    os.environ[SWEEP_PID] = str(os.getpid())
    _tracked = (uri, experiment)


def in_worker() -> bool:
    """Whether this process is a job the sweep process started itself (a joblib worker). A
    Slurm job inherits the variable too (sbatch exports the submitting environment) but is
    not a descendant: it stops on its own and must not signal a pid on another machine."""
    sweep = os.environ.get(SWEEP_PID)
    if not sweep or sweep == str(os.getpid()):
        return False
    try:
        return any(str(p.pid) == sweep for p in psutil.Process().parents())
    except psutil.Error:
        return False


_following = False


_worker = False  # this process is a job its sweep process started (`in_worker` at start)


def follow_parent() -> None:
    """SIGTERM to this process when the process it serves dies: the sweep process for a worker,
    `dvc repro` (skipping the shell it runs commands in) for a stage's command. Only there: a
    command started from a terminal outlives the terminal under `nohup`, as users expect."""
    global _following, _worker
    _worker = _worker or in_worker()
    if _following or not (_worker or "DVC_STAGE" in os.environ):
        return
    _following = True
    try:
        parent = psutil.Process().parent()
        while parent is not None and parent.name() in SHELLS and "DVC_STAGE" in os.environ:
            parent = parent.parent()
    except psutil.Error:
        return
    if parent is None or parent.pid == 1:
        return

    def watch() -> None:
        try:
            while parent.is_running() and parent.status() != psutil.STATUS_ZOMBIE:
                time.sleep(0.5)
        except psutil.Error:
            pass
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="follow-parent", daemon=True).start()


def exit_killed(err: Killed) -> None:
    """End this process after `err`: a worker at once (its parent is stopping the sweep), the
    sweep or a single run by unwinding."""
    # Once its sweep process is gone a worker has another parent, so `in_worker` says no:
    # what it was when it started is what counts (loky keeps a worker that sys.exit()s alive).
    if _worker or in_worker():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(err.exit_code)
    sys.exit(err.exit_code)
