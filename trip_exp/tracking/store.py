"""Where runs live and how to reach them: the tracking URI, one MLflow client per URI, the
experiment (created once, under a lock for a local sqlite store), and MLflow's failures to
reach or write the store turned into one-line `TrackingError`s."""

from __future__ import annotations

import errno
import os
import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from omegaconf import DictConfig

from trip_exp.config import PROJECT_ROOT
from trip_exp.errors import UserError
from trip_exp.locking import file_lock

from .provenance import redact
from .sqlite_reader import sqlite_path


def default_uri() -> str:
    """$MLFLOW_TRACKING_URI, else sqlite:///<project root>/mlflow.db."""
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{PROJECT_ROOT / 'mlflow.db'}"


def tracking_uri(cfg: DictConfig) -> str:
    """`tracking.uri`, else `default_uri()`."""
    return cfg.tracking.get("uri") or default_uri()


def missing_store(uri: str) -> Path | None:
    """The file a sqlite `uri` names when there is none: a reader must stop there, since MLflow
    would create an empty store in its place. None for a store that exists or a server."""
    path = sqlite_path(uri)
    return path if path is not None and not path.is_file() else None


class TrackingError(UserError, RuntimeError):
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
    return str(cfg.tracking.experiment)  # conf/tracking: trip_exp-<profile>-<data> by default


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
        tags = experiment_tags(name)
        if exp is not None:
            if exp.tags.get(EXPERIMENT_KIND) != MODEL_TRAINING:  # made by an older version
                for key, value in tags.items():
                    client.set_experiment_tag(exp.experiment_id, key, value)
            return exp.experiment_id
        location = None
        if uri.startswith("sqlite:///"):
            store = Path(uri.removeprefix("sqlite:///")).parent
            location = (store / "mlartifacts" / name).as_uri()
        try:
            return client.create_experiment(name, artifact_location=location, tags=tags)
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
# The pretraining's experiments (conf/pretrain.yaml: trip_exp-pretrain-<profile>, dvc.yaml:
# dvc-pretrain-<profile>) hold one run per pretrained net, judged by validation mIoU.
PRETRAIN_TAGS = {
    EXPERIMENT_KIND: MODEL_TRAINING,
    "mlflow.experiment.primaryMetric.name": "val_miou",
    "mlflow.experiment.primaryMetric.greaterIsBetter": "true",
    "mlflow.note.content": (
        "The twin-pretrained FCN-32s nets (`python -m trip_exp.pretraining`), the CPU "
        "stand-in for the NYUDv2 nets the paper starts every stream from: one run per "
        "modality (rgb, hha, d), trained on rooms the twin renders to label surfaces; "
        "`val_miou` is their validation mean IoU (percent). The approaches fine-tune them."
    ),
}


def experiment_tags(name: str) -> dict[str, str]:
    return PRETRAIN_TAGS if "pretrain" in name.split("-") else EXPERIMENT_TAGS


def browse_lines(uri: str, experiment_id: str) -> list[str]:
    """How to see an experiment's runs in the MLflow UI. MLflow 3's UI opens in its GenAI
    view unless the link asks for the training runs."""
    page = f"#/experiments/{experiment_id}/runs?workflowType=machine_learning"
    if uri.startswith("sqlite:"):
        return [
            f"browse: mlflow ui --backend-store-uri {uri} --workers 1",
            f"        then http://127.0.0.1:5000/{page}",
        ]
    return [f"browse: {redact(uri).rstrip('/')}/{page}"]
