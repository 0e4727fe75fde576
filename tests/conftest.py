"""Fixtures every test gets: private Hydra output folders, data cache and MLflow store, so a
test never writes into the project. The helpers themselves are in helpers.py."""

from __future__ import annotations

import pytest
from helpers import OUTPUTS, make_dataset


@pytest.fixture(autouse=True, scope="session")
def private_hydra_outputs(tmp_path_factory):
    """Where `run_app` and `start_app` put Hydra's output folders."""
    OUTPUTS.append(tmp_path_factory.mktemp("hydra-outputs"))
    yield
    OUTPUTS.clear()


@pytest.fixture(autouse=True, scope="session")
def private_data_cache(tmp_path_factory):
    """Twins and pretrained nets the tests make (also in their subprocesses) go to a folder of
    their own, never the project's data/cache/."""
    import os

    old = os.environ.get("TRIP_EXP_DATA")
    os.environ["TRIP_EXP_DATA"] = str(tmp_path_factory.mktemp("data-cache"))
    yield
    if old is None:
        os.environ.pop("TRIP_EXP_DATA", None)
    else:
        os.environ["TRIP_EXP_DATA"] = old


@pytest.fixture(autouse=True, scope="session")
def private_mlflow_store(tmp_path_factory):
    """Runs the tests start (and their subprocesses) log to a store of their own, never the
    project's mlflow.db."""
    import os

    uri = f"sqlite:///{tmp_path_factory.mktemp('mlflow')}/mlflow.db"
    old = os.environ.get("MLFLOW_TRACKING_URI")
    os.environ["MLFLOW_TRACKING_URI"] = uri
    yield uri
    if old is None:
        os.environ.pop("MLFLOW_TRACKING_URI", None)
    else:
        os.environ["MLFLOW_TRACKING_URI"] = old


@pytest.fixture(autouse=True, scope="session")
def one_core_per_worker():
    """Under pytest-xdist (`-n 2` in pyproject.toml) each worker has one core of two: torch
    there and in the apps the tests start uses one thread, so the workers do not fight."""
    import os

    if os.environ.get("PYTEST_XDIST_WORKER"):
        import torch

        torch.set_num_threads(1)
        os.environ["OMP_NUM_THREADS"] = "1"  # the tests' subprocesses
    yield


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """Where the smoke twin and its pretrained nets are made once for the session: one folder
    for all xdist workers (the twin and each net are written under a lock, so a worker that
    needs one another is making waits for it)."""
    import os

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the workers' common folder
    path = base / "cache"
    path.mkdir(exist_ok=True)
    return {"TRIP_EXP_DATA": str(path)}


@pytest.fixture
def dataset(tmp_path):
    root = tmp_path / "K2"
    files = make_dataset(root)
    return root, files
