"""The shared server a lab runs (scripts/mlflow_server.sh): MLflow on PostgreSQL with served
artifacts and basic auth. A request without a login is refused; a joblib sweep of several
workers logs through it with a lab member's login from MLflow's environment variables; its
artifacts come back through the server; the report rebuilds the tables from it; no password
reaches a logged config.

    python -m pytest -m slow tests/test_server.py   # installs postgresql first when root
"""

from __future__ import annotations

import base64
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from trip_exp.config import PROJECT_ROOT

pytestmark = pytest.mark.slow

SCRIPT = PROJECT_ROOT / "scripts" / "mlflow_server.sh"
EXPERIMENT = "trip_exp-smoke-synthetic"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    """The script's server in a throwaway folder (PostgreSQL's data in it), on free ports."""
    if os.geteuid() != 0 and not list(Path("/usr/lib/postgresql").glob("*/bin/initdb")):
        pytest.skip("no PostgreSQL: apt-get install postgresql")
    folder = Path(tempfile.mkdtemp(prefix="trip_exp-server-"))
    port = free_port()
    env = {
        **os.environ,
        "TRIP_EXP_SERVER_DIR": str(folder),
        "MLFLOW_PORT": str(port),
        "PG_PORT": str(free_port()),
        "MLFLOW_WORKERS": "4",
    }
    # Every call bounded in time: a server that hangs fails the test with its output.
    started = subprocess.run(
        [SCRIPT, "start"], env=env, capture_output=True, text=True, timeout=300
    )
    try:
        assert started.returncode == 0, started.stderr + started.stdout
        added = subprocess.run(
            [SCRIPT, "add-user", "lab"], env=env, capture_output=True, text=True, timeout=120
        )
        assert added.returncode == 0, added.stderr
        login = dict(kv.split("=", 1) for kv in added.stdout.split()[1:])
        yield {"url": f"http://127.0.0.1:{port}", "folder": folder, "login": login, "env": env}
    finally:
        subprocess.run([SCRIPT, "stop"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(folder, ignore_errors=True)


def status_of(url: str, user: str | None = None, password: str | None = None) -> int:
    request = urllib.request.Request(f"{url}/api/2.0/mlflow/experiments/search?max_results=1")
    if user:
        token = base64.b64encode(f"{user}:{password}".encode()).decode()
        request.add_header("Authorization", f"Basic {token}")
    try:
        with urllib.request.urlopen(request, timeout=30) as answer:
            return answer.status
    except urllib.error.HTTPError as err:
        return err.code


def test_a_request_without_a_login_is_refused(server, tmp_path):
    url, login = server["url"], server["login"]
    user, password = login["MLFLOW_TRACKING_USERNAME"], login["MLFLOW_TRACKING_PASSWORD"]
    assert status_of(url) == 401
    assert status_of(url, user, "wrong") == 401
    assert status_of(url, user, password) == 200
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_TRACKING_")}
    job = subprocess.run(
        [sys.executable, "-m", "trip_exp", "profile=smoke", "tracking=server"]
        + [f"tracking.uri={url}", f"hydra.run.dir={tmp_path}/run"],
        cwd=PROJECT_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert job.returncode == 2
    lines = job.stderr.strip().splitlines()
    assert lines == [
        f"error: tracking server {url} refused the credentials (HTTP 401): set "
        "MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD"
    ]


def module(name: str, *args: str, env: dict) -> subprocess.CompletedProcess:
    """`python -m NAME ARGS` from the project root, its output captured."""
    return subprocess.run(
        [sys.executable, "-m", name, *args],
        cwd=PROJECT_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )


def test_a_joblib_sweep_logs_through_the_server(server, tmp_path, cache):
    url, login = server["url"], server["login"]
    env = {**os.environ, **cache, **login}
    sweep = module(
        "trip_exp",
        *("-m", "fusion=none", "modality=rgb,d,hha", "profile=smoke", "train.threads=1"),
        *("hydra/launcher=joblib", "hydra.launcher.n_jobs=3", "tracking=server"),
        *(f"tracking.uri={url}", f"hydra.sweep.dir={tmp_path}/multirun"),
        env=env,
    )
    assert sweep.returncode == 0, sweep.stderr[-3000:]
    assert "sweep: 3 FINISHED" in sweep.stdout

    os.environ.update(login)  # this process's client logs in the way the jobs did
    try:
        client = MlflowClient(url)
        exp = client.get_experiment_by_name(EXPERIMENT)
        runs = client.search_runs([exp.experiment_id], max_results=200)
        approaches = [r for r in runs if r.data.tags.get("level") == "approach"]
        folds = [r for r in runs if r.data.tags.get("level") == "fold"]
        assert sorted(r.info.run_name for r in approaches) == ["none-d", "none-hha", "none-rgb"]
        assert len(folds) == 12 and {r.info.status for r in approaches + folds} == {"FINISHED"}
        for a in approaches:
            children = [f for f in folds if f.data.tags["mlflow.parentRunId"] == a.info.run_id]
            assert len(children) == 4
            # the login the server knows, not this machine's account
            assert a.data.tags["mlflow.user"] == login["MLFLOW_TRACKING_USERNAME"]
            assert "f1" in a.data.metrics

        # Artifacts: stored by the server, fetched through it (no shared filesystem).
        fold = folds[0]
        assert fold.info.artifact_uri.startswith("mlflow-artifacts:")
        got = Path(client.download_artifacts(fold.info.run_id, "", str(tmp_path / "dl")))
        with np.load(got / "predictions.npz") as saved:
            assert len(saved.files) == int(fold.data.params["fold.n_test"])
        for figure in ("pr_curve.png", "iou_vs_obj_det.png"):
            assert (got / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        stored = server["folder"] / "artifacts" / exp.experiment_id / fold.info.run_id
        assert (stored / "artifacts" / "predictions.npz").is_file()

        # The login never reaches what is logged.
        password = login["MLFLOW_TRACKING_PASSWORD"]
        for r in approaches:
            logged = [*r.data.params.values(), *r.data.tags.values()]
            text = Path(client.download_artifacts(r.info.run_id, "config.yaml", str(tmp_path)))
            assert not any(password in v for v in logged) and password not in text.read_text()

        # Another lab member logs to the same experiment (the script's EDIT default).
        added = subprocess.run(
            [SCRIPT, "add-user", "bob"],
            env=server["env"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        bob = dict(kv.split("=", 1) for kv in added.stdout.split()[1:])
        job = module(
            "trip_exp",
            *("fusion=none", "modality=rgb", "profile=smoke", "resume=false", "tracking=server"),
            *(f"tracking.uri={url}", f"hydra.run.dir={tmp_path}/bob"),
            env={**os.environ, **cache, **bob},
        )
        assert job.returncode == 0, job.stderr[-3000:]
        assert f"in experiment {EXPERIMENT}" in job.stdout

        report = module(
            "trip_exp.report",
            *("--tracking-uri", url, "--profile", "smoke", "--out", str(tmp_path / "results")),
            env=env,
        )
        assert report.returncode == 0, report.stderr[-3000:]
        assert "3/14 rows have a finished run" in report.stdout
        table = (tmp_path / "results" / "table1.md").read_text()
        f1 = {r.info.run_name: r.data.metrics["f1"] for r in approaches}  # bob's: the same
        assert all(r.data.tags.get("metric_unit") == "percent" for r in approaches)
        for name, value in f1.items():
            assert f"{value:.1f}" in table, (name, table)
    finally:
        for key in login:
            os.environ.pop(key, None)
