"""Hydra callbacks of a multirun: create the MLflow store and experiment once, before any job
starts (parallel jobs creating a fresh sqlite store corrupt it), make Ctrl-C and SIGTERM stop
every job (`stopping`), and list the jobs that did not finish at the end."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from trip_exp.progress import SweepProgress

from .stopping import follow_parent, mark_sweep_process, stop_on_signals

STATUS_FILE = "trip_exp_status.json"
SWEEP_JOBS = "TRIP_EXP_SWEEP_JOBS"  # how many jobs the sweep has (set by `python -m trip_exp`)
# The sweep's progress line, kept off the callback: launchers pickle callbacks to workers.
_PROGRESS: list[SweepProgress] = []


class SweepCallback(Callback):
    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        from trip_exp.tracking.sqlite_reader import experiment_exists
        from trip_exp.tracking.store import ensure_experiment, experiment_name, tracking_uri

        uri, name = tracking_uri(config), experiment_name(config)
        mark_sweep_process(uri, name)
        stop_on_signals()
        follow_parent()
        if not experiment_exists(uri, name):  # the usual repeat: no MLflow import needed
            ensure_experiment(uri, name)
        self.started_ms = int(time.time() * 1000)  # runs started after it are the sweep's
        jobs = int(os.environ.get(SWEEP_JOBS, "0"))
        _PROGRESS.append(SweepProgress(Path(config.hydra.sweep.dir), jobs, STATUS_FILE))
        _PROGRESS[-1].start()

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        while _PROGRESS:
            _PROGRESS.pop().stop()
        sweep_dir = Path(config.hydra.sweep.dir)
        statuses = [json.loads(p.read_text()) for p in sorted(sweep_dir.glob(f"*/{STATUS_FILE}"))]
        bad = [s for s in statuses if s.get("status") not in ("FINISHED", "SKIPPED")]
        counts = {}
        for s in statuses:
            counts[s.get("status")] = counts.get(s.get("status"), 0) + 1
        if statuses:
            print("sweep: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
        else:
            print("sweep: dry run, nothing ran" if config.get("dry_run") else "sweep: no job ran")
        for s in bad:
            print(f"  {s['status']}: {' '.join(s['overrides'])}: {s.get('error', '')}")
        if statuses:
            show_table(config, statuses, getattr(self, "started_ms", 0))
        if config.get("receipt"):
            if bad or not statuses:
                raise SystemExit(f"sweep incomplete: no receipt written to {config.receipt}")
            write_receipt(Path(config.receipt), statuses)


def show_table(config: DictConfig, statuses: list[dict], started_ms: int) -> None:
    """The sweep's approaches side by side (`report.sweep`); a store that cannot be read
    costs the table, not the sweep."""
    from trip_exp.report.sweep import summary
    from trip_exp.tracking.store import experiment_name, tracking_uri

    ids = [s["run_id"] for s in statuses if s.get("run_id")]
    try:
        lines = summary(tracking_uri(config), experiment_name(config), ids, started_ms)
    except Exception as err:  # noqa: BLE001  the jobs' results stand; only the table is lost
        lines = [f"(no sweep table: {type(err).__name__}: {err})"]
    print("\n".join(lines))


def write_receipt(path: Path, statuses: list[dict]) -> None:
    """The sweep's jobs and their MLflow runs: what a DVC stage records as its output."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    jobs = sorted(
        ({"overrides": s["overrides"], "run_id": s["run_id"]} for s in statuses),
        key=lambda j: j["overrides"],
    )
    runs = sorted(j["run_id"] for j in jobs)
    tmp.write_text(json.dumps({"runs": runs, "jobs": jobs}, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


class StoreCallback(Callback):
    """`python -m trip_exp.pretraining -m ...`: the store and the pretraining experiment
    first."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        from trip_exp.pretraining.pretrain import experiment_name
        from trip_exp.tracking.store import ensure_experiment, tracking_uri

        mark_sweep_process(tracking_uri(config), experiment_name(config))
        stop_on_signals()
        follow_parent()
        ensure_experiment(tracking_uri(config), experiment_name(config))
