"""MLflow runs: the run tree (experiment per profile and data set -> approach run -> fold
runs) and honest end states (FAILED on an exception, KILLED on Ctrl-C, SIGTERM or a Slurm
preemption), a stopped run continued by its rerun (`reopen`).

All calls go through an explicit `MlflowClient` on an explicit URI (`store.client_for`):
nothing depends on MLflow's global state or the working directory.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from trip_exp.errors import Killed

from .liveness import close_dead_runs
from .provenance import flat_params, input_roots, process_tags, redact, resume_key
from .sqlite_reader import finished_approach
from .store import (
    client_for,
    disk_full,
    ensure_experiment,
    experiment_name,
    store_lock,
    tracking_failure,
    tracking_uri,
)

# --- runs ------------------------------------------------------------------------------------


# The losses over iterations: MLflow's chart tab shows a metric prefix as its own section, and
# prefixed sections first, so these two open the tab above the one-value results.
TRAIN_LOSS, VAL_LOSS = "loss/train", "loss/val"


def finished_run(client, experiment_id: str, key: str, parent: str | None = None):
    """The newest FINISHED run with this resume key: an approach run, or the fold run under
    `parent` (`sqlite_reader.finished_approach` is the same query, read-only)."""
    filt = f"tags.resume_key = '{key}' and attributes.status = 'FINISHED'"
    filt += f" and tags.`mlflow.parentRunId` = '{parent}'" if parent else ""
    runs = client.search_runs(
        [experiment_id], filt, max_results=10, order_by=["attributes.start_time DESC"]
    )
    found = [r for r in runs if parent or "mlflow.parentRunId" not in r.data.tags]
    return found[0] if found else None


class Tracker:
    """One client on one experiment; creates runs and logs to them. Opening it ends the
    experiment's runs whose process is gone (`close_dead_runs`)."""

    def __init__(self, uri: str, experiment: str):
        self.uri = uri
        self.experiment_id = ensure_experiment(uri, experiment)
        self.client = client_for(uri)
        close_dead_runs(uri, experiment)

    def finished_run(self, key: str, parent: str | None = None):
        return finished_run(self.client, self.experiment_id, key, parent)

    def unfinished_run(self, key: str):
        """The newest approach run with this resume key that ended KILLED or FAILED (a job
        preempted, requeued, or stopped): the one a rerun continues, keeping its finished
        folds."""
        filt = f"tags.resume_key = '{key}' and attributes.status != 'FINISHED'"
        filt += " and attributes.status != 'RUNNING' and attributes.status != 'SCHEDULED'"
        runs = self.client.search_runs(
            [self.experiment_id], filt, max_results=20, order_by=["attributes.start_time DESC"]
        )
        found = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
        return found[0] if found else None

    def children(self, run_id: str):
        return self.client.search_runs(
            [self.experiment_id], f"tags.`mlflow.parentRunId` = '{run_id}'", max_results=1000
        )

    @contextmanager
    def run(
        self,
        name: str,
        tags: dict,
        parent: str | None = None,
        system_metrics: bool = False,
        reopen: str | None = None,
    ) -> Iterator[str]:
        """A run that ends FINISHED, FAILED (exception, logged as `error.txt` and the `error`
        tag) or KILLED (SIGTERM, Ctrl-C, or a Slurm preemption's exit); the exception is
        re-raised. `system_metrics`: CPU, memory and GPU use sampled every 10 s (MLflow's
        monitor). `reopen`: the id of an ended run to continue (RUNNING again, its `error`
        tag removed, `attempts` counted) instead of creating one."""
        tags = {k: str(v) for k, v in tags.items()} | process_tags()
        if parent:
            tags["mlflow.parentRunId"] = parent
        if reopen:
            run_id = reopen
            old = self.client.get_run(run_id).data.tags
            tags["attempts"] = str(int(old.get("attempts", "1")) + 1)
            if "error" in old:
                self.client.delete_tag(run_id, "error")
            self.client.update_run(run_id, status="RUNNING")
            self._set_tags(run_id, tags)
        else:
            run = self.client.create_run(self.experiment_id, tags=tags, run_name=name)
            run_id = run.info.run_id
        monitor = None
        if system_metrics:
            from mlflow.system_metrics.system_metrics_monitor import SystemMetricsMonitor

            monitor = SystemMetricsMonitor(run_id, sampling_interval=10, tracking_uri=self.uri)
            monitor.start()
        try:
            yield run_id
        except (Killed, KeyboardInterrupt, SystemExit) as err:
            # SystemExit: submitit's exit after requeueing a preempted or timed-out job
            self._end(run_id, "KILLED", f"{type(err).__name__}: {err}")
            print(f"run {name} ({run_id}) ended KILLED", file=sys.stderr)
            raise
        except BaseException as err:
            failure = tracking_failure(err, self.uri)
            if failure is not None and not disk_full(err):  # ending would fail the same way
                raise
            # A full disk may still take the few bytes that end the run; no traceback file.
            trace = "" if failure is not None else traceback.format_exc()
            try:
                err.error_txt = self._end(run_id, "FAILED", f"{type(err).__name__}: {err}", trace)
            except Exception:
                err.left_running = [*getattr(err, "left_running", []), run_id]
            raise
        else:
            self.client.set_terminated(run_id, "FINISHED")
        finally:
            if monitor is not None:
                monitor.finish()

    def _set_tags(self, run_id: str, tags: dict[str, str]) -> None:
        from mlflow.entities import RunTag

        self.client.log_batch(run_id, tags=[RunTag(k, v) for k, v in tags.items()])

    def _end(self, run_id: str, status: str, message: str, trace: str = "") -> bool:
        """End the run with `status`; True when the traceback was logged as error.txt."""
        if status == "KILLED":  # one quick try: a stop must not wait out a server's retries
            with _env(MLFLOW_HTTP_REQUEST_MAX_RETRIES="0", MLFLOW_HTTP_REQUEST_TIMEOUT="5"):
                return self._end_now(run_id, status, message, trace)
        return self._end_now(run_id, status, message, trace)

    def _end_now(self, run_id: str, status: str, message: str, trace: str) -> bool:
        written = False
        try:
            self.client.set_tag(run_id, "error", redact(message[:5000]))
            if trace:
                try:
                    self.client.log_text(run_id, trace, "error.txt")
                    written = True
                except OSError:  # a full disk: the run still ends, without the file
                    pass
        finally:
            self.client.set_terminated(run_id, status)
        return written

    def log_params(self, run_id: str, values: dict) -> None:
        from mlflow.entities import Param

        params = [Param(k, str(v)) for k, v in values.items()]
        for i in range(0, len(params), 100):
            self.client.log_batch(run_id, params=params[i : i + 100])

    def log_provenance(self, run_id: str, cfg: DictConfig, overrides, provenance: dict) -> None:
        c = self.client
        self.log_params(run_id, approach_params(flat_params(cfg)))
        c.log_text(run_id, redact(OmegaConf.to_yaml(cfg, resolve=True)), "config.yaml")
        c.log_dict(run_id, {"overrides": [redact(o) for o in overrides]}, "overrides.json")
        if provenance["git"]["diff"]:
            c.log_text(run_id, provenance["git"]["diff"], "git.diff")

    def log_metrics(self, run_id: str, values: dict[str, float], step: int = 0) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = [Metric(k, float(v), now, step) for k, v in values.items()]
        self.client.log_batch(run_id, metrics=metrics)

    def log_history(self, run_id: str, key: str, history: list[tuple[int, float]]) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = [Metric(key, float(v), now, int(step)) for step, v in history]
        for i in range(0, len(metrics), 1000):
            self.client.log_batch(run_id, metrics=metrics[i : i + 1000])

    def live_losses(self, run_id: str):
        """An `on_validate` for `train.train`: the training and validation losses logged at
        each validation, the iteration as their step, so they can be watched as a net trains."""

        def log(train_losses, val):
            self.log_history(run_id, TRAIN_LOSS, train_losses)
            self.log_history(run_id, VAL_LOSS, [val])

        return log

    def log_file(self, run_id: str, path: Path, artifact_path: str | None = None) -> None:
        self.client.log_artifact(run_id, str(path), artifact_path)

    def log_table(self, run_id: str, columns: dict, name: str) -> None:
        """Columns as an MLflow table (`<name>.json`, shown by the UI's artifact view and
        comparable across runs in its evaluation view)."""
        data = {k: [x if isinstance(x, str) else float(x) for x in v] for k, v in columns.items()}
        self.client.log_table(run_id, data=data, artifact_file=f"{name}.json")

    def log_dataset(
        self, run_id: str, name: str, digest: str, source: Path, role: str, profile: dict
    ) -> None:
        """The data a run used, as an MLflow dataset input: `role` (train, val, test or
        cross-validation) is its context; `profile` says what it holds."""
        from mlflow.entities import Dataset, DatasetInput, InputTag

        dataset = Dataset(
            name, digest[:16], "local", str(source), profile=json.dumps(profile, sort_keys=True)
        )
        from mlflow.exceptions import MlflowException

        tags = [InputTag("mlflow.data.context", role)]
        # MLflow checks whether the dataset exists, then inserts it: two jobs logging the same
        # one at once collide (UNIQUE constraint). Under the store lock, and once more after.
        for attempt in (1, 2):
            try:
                with store_lock(self.uri):
                    return self.client.log_inputs(run_id, datasets=[DatasetInput(dataset, tags)])
            except MlflowException as err:
                if attempt == 2 or "UNIQUE constraint" not in str(err):
                    raise
                time.sleep(0.5)

    def download(self, run_id: str, path: str, dst: Path) -> Path:
        return Path(self.client.download_artifacts(run_id, path, str(dst)))


def approach_params(params: dict[str, str]) -> dict[str, str]:
    """An approach run's params without what says nothing about it: checkpoints not set
    (`model.weights.d: None`) and the pretraining's recipe (`profile.pretrain.*`, the
    pretraining runs' own params; the nets' digests are tags). The full config stays in the
    run's config.yaml."""
    return {
        k: v
        for k, v in params.items()
        if not k.startswith("profile.pretrain.")
        and not (k.startswith("model.weights.") and v == "None")
    }


def lookup(cfg: DictConfig) -> tuple[str, str, str] | None:
    """(store URI, experiment, resume key) a job's earlier runs are found by, or None when
    resume=false or its data is not made yet (then it has none). Cheap: no torch, the data
    digest cached by file sizes and times."""
    from trip_exp.data import existing_root

    root = existing_root(cfg.data) if cfg.resume else None
    roots = [] if root is None else input_roots(cfg, root)
    if not roots or not all(r.is_dir() for r in roots):
        return None
    return tracking_uri(cfg), experiment_name(cfg), resume_key(cfg, roots)


def continued(cfg: DictConfig) -> tuple[str, str, list[str]] | None:
    """For a dry run: the stopped run this job would continue, its status and kept folds
    (`sqlite_reader.continued_approach`); None when none, or the store is not local sqlite."""
    from .sqlite_reader import continued_approach

    if (found := lookup(cfg)) is None:
        return None
    try:
        return continued_approach(*found)
    except LookupError:
        return None


def finished_line(name: str, run_id: str) -> str:
    """What a job that is skipped says, wherever it learns so (the job, the run, the dry run)."""
    return f"{name}: already finished as run {run_id} (resume=false reruns it)"


def already_finished(cfg: DictConfig, create: bool = True) -> tuple[str, str] | None:
    """(run id, run name) of the FINISHED approach run with this config's resume key, or None
    (also when resume=false, or the twin is not generated yet). Cheap: no torch, the data
    digest cached by file sizes and times, and for a local sqlite store not even MLflow, so a
    repeated sweep costs little more than Hydra's start-up. `create=False` (a dry run) never
    creates the store or the experiment."""
    if (found := lookup(cfg)) is None:
        return None
    uri, name, key = found
    try:
        return finished_approach(uri, name, key)
    except LookupError:  # not a local sqlite store, or one this reader does not understand
        pass
    if create:
        run = Tracker(uri, name).finished_run(key)
    elif uri.startswith("sqlite:///"):
        return None  # no store yet: nothing finished
    else:
        exp = client_for(uri).get_experiment_by_name(name)
        run = None if exp is None else finished_run(client_for(uri), exp.experiment_id, key)
    return None if run is None else (run.info.run_id, run.info.run_name)


@contextmanager
def _env(**values: str) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def temp_dir():
    return tempfile.TemporaryDirectory(prefix="trip_exp_")
