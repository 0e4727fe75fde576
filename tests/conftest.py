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


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """Where the smoke twin and its pretrained nets are made once for the session."""
    return {"TRIP_EXP_DATA": str(tmp_path_factory.mktemp("cache"))}


@pytest.fixture
def dataset(tmp_path):
    root = tmp_path / "K2"
    files = make_dataset(root)
    return root, files
