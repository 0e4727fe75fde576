"""What a user sees in MLflow's UI, rendered by headless Chromium (Debian's `chromium`
package): the experiment's link opens the training-runs view with the approach runs listed,
not MLflow 3's GenAI view. Slow (an MLflow UI server and a browser)."""

from __future__ import annotations

import html
import re
import shutil
import subprocess

import pytest
from helpers import run_app, start_mlflow, stop_mlflow

CHROMIUM = shutil.which("chromium")


def render(url: str, *, screenshot=None) -> str:
    """The page's text once its scripts ran (or a PNG of it)."""
    args = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1600,1000",
        "--virtual-time-budget=30000",
    ]
    args += [f"--screenshot={screenshot}"] if screenshot else ["--dump-dom"]
    proc = subprocess.run([*args, url], capture_output=True, text=True, timeout=180)
    text = re.sub(r"<style.*?</style>|<[^>]+>", " ", proc.stdout, flags=re.S)
    return html.unescape(re.sub(r"\s+", " ", text))


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_the_printed_link_opens_the_training_runs_with_the_approaches(tmp_path, cache):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = run_app(
        "-m",
        "fusion=none",
        "modality=rgb,d",
        "profile=smoke",
        f"tracking.uri={uri}",
        f"hydra.sweep.dir={tmp_path}/sweep",
        env=cache,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    link = re.search(r"then http://127\.0\.0\.1:5000/(\S+)", proc.stdout)
    assert link, proc.stdout[-2000:]
    ui, url = start_mlflow("ui", "--backend-store-uri", uri)
    try:
        page = render(f"{url}/{link[1]}")
        render(f"{url}/{link[1]}", screenshot=tmp_path / "runs.png")
    finally:
        stop_mlflow(ui)
    assert "Send your first trace" not in page, page[:2000]  # not the GenAI overview
    assert "none-rgb" in page and "none-d" in page, page[:3000]
    assert "Run Name" in page and "python -m trip_exp" in page  # the runs table, its Source
    assert "cross-validation" in page  # the dataset input with its role
    assert (tmp_path / "runs.png").stat().st_size > 20_000
