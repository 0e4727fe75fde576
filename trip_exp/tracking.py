"""MLflow: the run tree (experiment per profile and data set -> approach run -> fold runs),
provenance on every run, and honest end states (FAILED on an exception, KILLED on Ctrl-C or
SIGTERM).

All calls go through an explicit `MlflowClient` on an explicit URI: nothing depends on
MLflow's global state or the working directory.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from .config import PROJECT_ROOT
from .locking import cache_dir, file_lock
from .stopping import Killed

# Keys that say where or how a run is done, not what it computes: left out of the hash.
UNHASHED = ("tracking", "resume", "dry_run", "receipt", "hydra", "grid", "grids")
# Ditto inside `train`: the device and autocast choice do not change the experiment.
UNHASHED_TRAIN = ("device", "threads")
# Where the twin is cached is not what it is (its parameters are hashed; the run records the
# data set's content digest).
UNHASHED_DATA = ("cache_dir",)
UNHASHED_PROFILE = ("system_metrics",)  # what is tracked, not what is computed


def default_uri() -> str:
    """$MLFLOW_TRACKING_URI, else sqlite:///<project root>/mlflow.db."""
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{PROJECT_ROOT / 'mlflow.db'}"


def tracking_uri(cfg: DictConfig) -> str:
    """`tracking.uri`, else `default_uri()`."""
    return cfg.tracking.get("uri") or default_uri()


class TrackingError(RuntimeError):
    """The MLflow store cannot be reached or written; the message names it."""


def bound_tracking(cfg: DictConfig) -> None:
    """Give an unreachable tracking server `tracking.timeout_s` (all retries together), not
    MLflow's default of several minutes; an explicit MLFLOW_HTTP_REQUEST_* variable wins.
    Set before MLflow's first request, so the job's workers inherit it too."""
    budget = float(cfg.tracking.get("timeout_s") or 60)
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    # three attempts of at most a quarter each, and 1 + 2 s of back-off between them
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", str(max(1, int(budget / 4))))


def check_store(uri: str) -> None:
    """A local sqlite store must be writable: one line naming the path, before any run."""
    if not uri.startswith("sqlite:///"):
        return
    db = Path(uri.removeprefix("sqlite:///"))
    folder = next((p for p in [db.parent, *db.parent.parents] if p.exists()), None)
    if db.exists() and not os.access(db, os.W_OK):
        raise TrackingError(f"tracking store {db} is not writable")
    if folder is not None and not folder.is_dir():
        raise TrackingError(f"tracking store {db}: {folder} is not a folder")
    if not db.exists() and (folder is None or not os.access(folder, os.W_OK | os.X_OK)):
        raise TrackingError(f"tracking store {db}: cannot create it in {folder}")


def tracking_failure(err: BaseException, uri: str) -> TrackingError | None:
    """`err` as a one-line TrackingError when it is MLflow failing to reach or write the
    store, or a full disk (not a bug of ours), else None. Runs that could not be ended are
    listed: they stay RUNNING until the next run of the experiment marks them KILLED."""
    from mlflow.exceptions import MlflowException

    if isinstance(err, TrackingError):
        return err
    text = str(err)
    left = getattr(err, "left_running", [])
    tail = (
        f"; left RUNNING (marked KILLED by the experiment's next run): {', '.join(left)}"
        if left
        else ""
    )
    if disk_full(err):
        if getattr(err, "filename", None):
            return TrackingError(f"disk full: cannot write {err.filename}{tail}")
        return TrackingError(f"disk full: tracking store {redact(uri)}: {_first_line(text)}{tail}")
    refused = re.search(r"error code (401|403)\b", text)
    if isinstance(err, MlflowException) and refused:
        why = {
            "401": "refused the credentials (HTTP 401): set MLFLOW_TRACKING_USERNAME and "
            "MLFLOW_TRACKING_PASSWORD",
            "403": "denied this user access to the experiment (HTTP 403): ask its admin for "
            "EDIT permission",
        }[refused.group(1)]
        return TrackingError(f"tracking server {redact(uri)} {why}{tail}")
    causes = ("Connection refused", "timed out", "Name or service not known", "Max retries")
    if isinstance(err, MlflowException) and (
        "API request to" in text or any(c in text for c in causes)
    ):
        cause = next((c for c in causes if c in text), "no answer")
        return TrackingError(f"tracking server {redact(uri)} unreachable ({cause}){tail}")
    if isinstance(err, (MlflowException, OSError)) and "readonly database" in text:
        return TrackingError(
            f"tracking store {redact(uri)} cannot be written: {_first_line(text)}{tail}"
        )
    return None


def disk_full(err: BaseException) -> bool:
    text = str(err)
    return (
        (isinstance(err, OSError) and err.errno == errno.ENOSPC)
        or "database or disk is full" in text
        or "No space left on device" in text
    )


def _first_line(text: str) -> str:
    return redact(text.strip().splitlines()[0][:300]) if text.strip() else ""


_CLIENTS: dict = {}


def client_for(uri: str):
    """One client (one database engine) per URI and process."""
    if uri not in _CLIENTS:
        import logging

        from mlflow.tracking import MlflowClient

        for name in ("mlflow.store.db.utils", "alembic"):  # table creation chatter
            logging.getLogger(name).setLevel(logging.WARNING)
        # each retry of an unreachable server; the job names the server once when it gives up
        logging.getLogger("urllib3.connectionpool").setLevel(logging.ERROR)
        os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
        # A server's "View run at" line on every run's end (one more request): the job
        # prints its own link to the runs.
        os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")
        _CLIENTS[uri] = MlflowClient(tracking_uri=uri)
    return _CLIENTS[uri]


def experiment_name(cfg: DictConfig) -> str:
    return cfg.tracking.get("experiment") or f"trip_exp-{cfg.profile.name}-{cfg.data.name}"


@contextmanager
def store_lock(uri: str) -> Iterator[None]:
    """For a local sqlite store: an exclusive lock between processes (flock on <db>.lock),
    since processes creating a fresh store at once race MLflow's schema migration."""
    if not uri.startswith("sqlite:///"):
        yield
        return
    db = Path(uri.removeprefix("sqlite:///"))
    with file_lock(db.with_name(db.name + ".lock")):
        yield


def ensure_experiment(uri: str, name: str) -> str:
    """Create the store and the experiment if needed, under `store_lock`: any number of
    processes and sweeps may start at once on a fresh store."""
    from mlflow.exceptions import MlflowException

    with store_lock(uri):
        client = client_for(uri)
        exp = client.get_experiment_by_name(name)
        if exp is not None:
            if exp.tags.get(EXPERIMENT_KIND) != MODEL_TRAINING:  # made by an older version
                for key, value in EXPERIMENT_TAGS.items():
                    client.set_experiment_tag(exp.experiment_id, key, value)
            return exp.experiment_id
        location = None
        if uri.startswith("sqlite:///"):
            store = Path(uri.removeprefix("sqlite:///")).parent
            location = (store / "mlartifacts" / name).as_uri()
        try:
            return client.create_experiment(name, artifact_location=location, tags=EXPERIMENT_TAGS)
        except MlflowException:  # a server store: created by another client meanwhile
            time.sleep(0.5)
            exp = client.get_experiment_by_name(name)
            if exp is None:
                raise
            return exp.experiment_id


# MLflow 3's UI opens an experiment in its GenAI view unless it is tagged as model training.
EXPERIMENT_KIND, MODEL_TRAINING = "mlflow.experimentKind", "custom_model_development"
EXPERIMENT_TAGS = {
    EXPERIMENT_KIND: MODEL_TRAINING,
    "mlflow.experiment.primaryMetric.name": "f1",
    "mlflow.experiment.primaryMetric.greaterIsBetter": "true",
    "mlflow.note.content": (
        "Trip hazard detection on construction sites (McMahon et al., RA-L 2017): one run per "
        "approach (fusion x modality, fold-averaged metrics at the max-F1 threshold), one "
        "child run per cross-validation fold. `python -m trip_exp.report` logs Tables I and "
        "II to a `report` run."
    ),
}


# --- provenance ------------------------------------------------------------------------------


def hashed_config(cfg: DictConfig) -> dict:
    data = OmegaConf.to_container(cfg, resolve=True)
    for key in UNHASHED:
        data.pop(key, None)
    for key in UNHASHED_TRAIN:
        data.get("train", {}).pop(key, None)
    for key in UNHASHED_DATA:
        data.get("data", {}).pop(key, None)
    for key in UNHASHED_PROFILE:
        data.get("profile", {}).pop(key, None)
    return data


def config_hash(cfg: DictConfig) -> str:
    text = json.dumps(hashed_config(cfg), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# The code whose change is a new result: the experiment stages' code deps in dvc.yaml (a test
# keeps the two equal), and the pretraining code where nets are pretrained on demand.
RESULT_CODE = (
    "trip_exp/experiment.py",
    "trip_exp/train.py",
    "trip_exp/metrics.py",
    "trip_exp/data/__init__.py",
    "trip_exp/data/layout.py",
    "trip_exp/data/folds.py",
    "trip_exp/data/dataset.py",
    "trip_exp/models",
)
TWIN_INIT_CODE = ("trip_exp/pretrain.py",)


def code_fingerprint(paths=RESULT_CODE) -> str:
    """sha256 over the named source files (folders: their .py files), 16 hex digits."""
    base = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for name in paths:
        path = base / name
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(base)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def resume_key(cfg: DictConfig, roots: list[Path]) -> str:
    """What a finished run is reused for: the same config hash, data (the content digest of
    every input folder), code (`RESULT_CODE`) and starting weights (their content digest)."""
    init = cfg.model.get("init")
    weights = {}
    if init == "weights":
        for source, path in (cfg.model.get("weights") or {}).items():
            if path and Path(path).is_file():
                weights[source] = file_digest(Path(path))
    parts = {
        "config": config_hash(cfg),
        "data": [data_digest(r) for r in roots],
        "code": code_fingerprint(RESULT_CODE + (TWIN_INIT_CODE if init == "twin" else ())),
        "weights": weights,
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


def input_roots(cfg: DictConfig, root: Path) -> list[Path]:
    """The data set, then any folder of derived inputs (HHA written beside it)."""
    return [Path(root)] + ([Path(cfg.data.hha_root)] if cfg.data.get("hha_root") else [])


_USERINFO = re.compile(r"(?<=://)[^/\s@]+@")


def redact(text: str) -> str:
    """A URI's user name and password (`http://user:token@host`) replaced by `***`."""
    return _USERINFO.sub("***@", text)


def flat_params(cfg: DictConfig) -> dict[str, str]:
    out: dict[str, str] = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}{k}.")
        else:
            out[prefix[:-1]] = redact(str(node))[:6000]

    data = OmegaConf.to_container(cfg, resolve=True)
    for key in NOT_PARAMS:
        data.pop(key, None)
    for key in NOT_DATA_PARAMS:
        data.get("data", {}).pop(key, None)
    walk(data, "")
    return out


# Not logged as params (the full config is the run's config.yaml): how the job was run, not
# what it computed; the twin's size is already there as profile.twin.*.
NOT_PARAMS = ("hydra", "tracking", "resume", "dry_run", "receipt", "grids")
NOT_DATA_PARAMS = ("cache_dir", "height", "width", "frames")


# What `dvc repro` itself writes while it runs: not a change of the code that made a run.
PIPELINE_OUTPUTS = (":(exclude)dvc.lock", ":(exclude)results", ":(exclude)data")


def git_state(root: Path = PROJECT_ROOT) -> dict[str, str]:
    """Commit, a dirty flag and the diff against HEAD (untracked files listed), leaving out
    the pipeline's own outputs (`PIPELINE_OUTPUTS`)."""

    def git(*args):
        return subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, check=False
        ).stdout

    commit = git("rev-parse", "HEAD").strip()
    if not commit:
        return {"commit": "unknown", "dirty": "unknown", "diff": ""}
    status = git("status", "--porcelain", "--untracked-files=normal", "--", ".", *PIPELINE_OUTPUTS)
    diff = git("diff", "HEAD", "--", ".", *PIPELINE_OUTPUTS)
    untracked = [line[3:] for line in status.splitlines() if line.startswith("??")]
    if untracked:
        diff += "\n# untracked files:\n" + "\n".join(f"#   {p}" for p in untracked) + "\n"
    return {"commit": commit, "dirty": str(bool(status.strip())).lower(), "diff": diff}


def data_digest(root: Path) -> str:
    """sha256 over every file's relative path and bytes; cached in the user's cache folder
    (never in the data set, which may be read-only or a DVC output) by a fingerprint of names,
    sizes and modification times."""
    root = Path(root).resolve()
    files = sorted(p for p in root.rglob("*") if p.is_file())
    stats = [(str(p.relative_to(root)), p.stat().st_size, p.stat().st_mtime_ns) for p in files]
    fingerprint = hashlib.sha256(json.dumps(stats).encode()).hexdigest()
    cache = cache_dir() / f"digest-{hashlib.sha256(str(root).encode()).hexdigest()[:16]}.json"
    try:
        cached = json.loads(cache.read_text())
        if cached["fingerprint"] == fingerprint:
            return cached["digest"]
    except (OSError, ValueError, KeyError):
        pass
    h = hashlib.sha256()
    for p in files:
        h.update(str(p.relative_to(root)).encode() + b"\0")
        with open(p, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    digest = h.hexdigest()
    try:
        cache.parent.mkdir(exist_ok=True)
        cache.write_text(json.dumps({"fingerprint": fingerprint, "digest": digest}))
    except OSError:  # a read-only project still gets its digest
        pass
    return digest


def file_digest(path: Path) -> str:
    """sha256 of one file (a checkpoint), 16 hex digits."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def library_versions() -> dict[str, str]:
    import cv2
    import hydra
    import mlflow
    import torch

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "hydra": hydra.__version__,
        "mlflow": mlflow.__version__,
        "opencv": cv2.__version__,
    }


# --- runs ------------------------------------------------------------------------------------


class Tracker:
    """One client on one experiment; creates runs and logs to them. Opening it ends the
    experiment's runs whose process is gone (`close_dead_runs`)."""

    def __init__(self, uri: str, experiment: str):
        self.uri = uri
        self.experiment_id = ensure_experiment(uri, experiment)
        self.client = client_for(uri)
        close_dead_runs(uri, experiment)

    def finished_run(self, key: str, parent: str | None = None):
        """The newest FINISHED run with this resume key (under `parent` when given)."""
        filt = f"tags.resume_key = '{key}' and attributes.status = 'FINISHED'"
        filt += f" and tags.`mlflow.parentRunId` = '{parent}'" if parent else ""
        runs = self.client.search_runs(
            [self.experiment_id], filt, max_results=1, order_by=["attributes.start_time DESC"]
        )
        found = [r for r in runs if parent or "mlflow.parentRunId" not in r.data.tags]
        return found[0] if found else None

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
        self.log_params(run_id, flat_params(cfg))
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
            self.log_history(run_id, "train_loss", train_losses)
            self.log_history(run_id, "val_loss_history", [val])

        return log

    def log_file(self, run_id: str, path: Path, artifact_path: str | None = None) -> None:
        self.client.log_artifact(run_id, str(path), artifact_path)

    def log_table(self, run_id: str, columns: dict, name: str) -> None:
        """Columns as an MLflow table (`<name>.json`, shown by the UI's artifact view and
        comparable across runs in its evaluation view)."""
        data = {k: [float(x) for x in v] for k, v in columns.items()}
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


def already_finished(cfg: DictConfig, create: bool = True) -> tuple[str, str] | None:
    """(run id, run name) of the FINISHED approach run with this config's resume key, or None
    (also when resume=false, or the twin is not generated yet). Cheap: no torch, the data
    digest cached by file sizes and times, and for a local sqlite store not even MLflow, so a
    repeated sweep costs little more than Hydra's start-up. `create=False` (a dry run) never
    creates the store or the experiment."""
    from .data import existing_root

    if not cfg.resume:
        return None
    root = existing_root(cfg.data)
    if root is None:
        return None
    roots = input_roots(cfg, root)
    if not all(r.is_dir() for r in roots):
        return None
    uri, name, key = tracking_uri(cfg), experiment_name(cfg), resume_key(cfg, roots)
    try:
        return _finished_in_sqlite(uri, name, key)
    except LookupError:  # not a local sqlite store, or one this reader does not understand
        if not create:
            if uri.startswith("sqlite:///"):
                return None  # no store yet: nothing finished
            exp = client_for(uri).get_experiment_by_name(name)
            if exp is None:
                return None
            filt = f"tags.resume_key = '{key}' and attributes.status = 'FINISHED'"
            runs = client_for(uri).search_runs([exp.experiment_id], filt, max_results=10)
            runs = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
            return (runs[0].info.run_id, runs[0].info.run_name) if runs else None
        run = Tracker(uri, name).finished_run(key)
        return None if run is None else (run.info.run_id, run.info.run_name)


_FINISHED_SQL = """
SELECT r.run_uuid, r.name FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'resume_key' AND h.value = ?
WHERE e.name = ? AND e.lifecycle_stage = 'active' AND r.lifecycle_stage = 'active'
  AND r.status = 'FINISHED'
  AND NOT EXISTS (SELECT 1 FROM tags p WHERE p.run_uuid = r.run_uuid
                  AND p.key = 'mlflow.parentRunId')
ORDER BY r.start_time DESC LIMIT 1
"""


def _read_store(uri: str, sql: str, args: tuple) -> list[tuple]:
    """Rows of a read-only query on a local sqlite store; LookupError when there is none or
    it cannot be read (not sqlite, no file yet, another schema)."""
    import sqlite3

    if not uri.startswith("sqlite:///"):
        raise LookupError(uri)
    path = Path(uri.removeprefix("sqlite:///"))
    if not path.is_file():
        raise LookupError(uri)
    try:
        con = sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True, timeout=30)
        try:
            return con.execute(sql, args).fetchall()
        finally:
            con.close()
    except sqlite3.Error as err:
        raise LookupError(str(err)) from None


def experiment_exists(uri: str, name: str) -> bool:
    """Whether a local sqlite store already holds the experiment (without importing MLflow)."""
    sql = "SELECT 1 FROM experiments WHERE name = ? AND lifecycle_stage = 'active'"
    try:
        return bool(_read_store(uri, sql, (name,)))
    except LookupError:
        return False


def _finished_in_sqlite(uri: str, experiment: str, key: str) -> tuple[str, str] | None:
    """The same look-up as `Tracker.finished_run`, read-only, straight from MLflow's sqlite
    tables. Raises LookupError whenever it cannot answer, so the caller asks MLflow."""
    if not experiment_exists(uri, experiment):
        raise LookupError(experiment)  # MLflow creates it
    rows = _read_store(uri, _FINISHED_SQL, (key, experiment))
    return rows[0] if rows else None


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
        found = _read_store(uri, _RUNNING_SQL, (experiment,))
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


def provenance_tags(
    cfg: DictConfig, roots: list[Path], git: dict, chash: str, key: str
) -> dict[str, str]:
    """`roots`: the data set, then any folder of derived inputs (`input_roots`)."""
    digests = [data_digest(r) for r in roots]
    digest = (
        digests[0] if len(digests) == 1 else hashlib.sha256("".join(digests).encode()).hexdigest()
    )
    tags = {
        "config_hash": chash,
        "resume_key": key,
        "code_fingerprint": code_fingerprint(),
        "mlflow.source.git.commit": git["commit"],
        "mlflow.source.git.dirty": git["dirty"],
        "mlflow.source.name": "python -m trip_exp",
        "mlflow.source.type": "LOCAL",
        "mlflow.user": _user(),
        "data_digest": digest,
        "data_root": str(roots[0]),
        "seed": str(cfg.seed),
        "fusion": cfg.fusion.name,
        "modality": cfg.modality.name,
        "model": cfg.model.name,
        "profile": cfg.profile.name,
        "folds": cfg.folds.name,
    }
    tags.update({f"version.{k}": v for k, v in library_versions().items()})
    return tags


def process_tags() -> dict[str, str]:
    """Where a run is computed: host and pid, and inside a Slurm job its id, array task, node
    and requeue count, so that a run left RUNNING can be checked against its process or job."""
    env = os.environ
    import psutil

    started = int(psutil.Process().create_time() * 1000)
    tags = {"host": platform.node(), "pid": str(os.getpid()), "process_start": str(started)}
    if "SLURM_JOB_ID" in env:
        tags["slurm.job_id"] = env["SLURM_JOB_ID"]
        tags["slurm.restart_count"] = env.get("SLURM_RESTART_COUNT", "0")
        for tag, var in (
            ("slurm.array_job_id", "SLURM_ARRAY_JOB_ID"),
            ("slurm.array_task_id", "SLURM_ARRAY_TASK_ID"),
            ("slurm.node", "SLURMD_NODENAME"),
            ("slurm.partition", "SLURM_JOB_PARTITION"),
        ):
            if env.get(var):
                tags[tag] = env[var]
    return tags


def _user() -> str:
    import getpass

    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (some containers)
        return str(os.getuid())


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
