"""What a user sees in MLflow's UI, rendered by headless Chromium (Debian's `chromium`
package): the experiment's link opens the training-runs view with the approach runs listed,
not MLflow 3's GenAI view. Slow (an MLflow UI server and a browser)."""

from __future__ import annotations

import html
import re
import shutil
import subprocess
import sys

import pytest
from helpers import run_app, start_mlflow, stop_mlflow

CHROMIUM = shutil.which("chromium")


def chromium(url: str, *args: str, size="1600,1000", budget=30000):
    """Headless Chromium on `url` with `args` (--dump-dom, --screenshot=...)."""
    base = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]
    base += [f"--window-size={size}", f"--virtual-time-budget={budget}"]
    return subprocess.run([*base, *args, url], capture_output=True, text=True, timeout=180)


def render(url: str, *, screenshot=None) -> str:
    """The page's text once its scripts ran (or a PNG of it)."""
    proc = chromium(url, f"--screenshot={screenshot}" if screenshot else "--dump-dom")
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


PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = [...document.images];
  const bad = imgs.filter((i) => !(i.complete && i.naturalWidth > 0)).length;
  const shown = (id) => {
    const e = document.getElementById(id);
    return !!e && e.getBoundingClientRect().height > 0;
  };
  const probe = document.createElement("pre");
  probe.id = "probe";
  const seen = `verdicts=${shown("verdicts")} forest=${shown("fig-claims")}`;
  probe.textContent = `images=${imgs.length} broken=${bad} ${seen}`;
  document.body.appendChild(probe);
});
</script>"""


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_the_html_report_renders_with_every_image_and_no_console_error(tmp_path, cache):
    """The smoke runs' report.html in headless Chromium: every image loads, the verdict
    table and the forest plot are on the page, the console shows no error."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = run_app(
        "-m",
        "fusion=none,late_prop",
        "modality=hha",
        "seed=0,1",
        "profile=smoke",
        f"tracking.uri={uri}",
        f"hydra.sweep.dir={tmp_path}/sweep",
        env=cache,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = tmp_path / "report"
    report = subprocess.run(
        [
            sys.executable,
            "-m",
            "trip_exp.report",
            "--tracking-uri",
            uri,
            "--profile",
            "smoke",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    page = (out / "report.html").read_text()
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", PROBE + "</body>"))
    logging = ("--enable-logging=stderr", "--v=0", "--dump-dom")
    seen = chromium(probed.as_uri(), *logging, size="1280,2000", budget=10000)
    found = re.search(r"images=(\d+) broken=(\d+) verdicts=(\w+) forest=(\w+)", seen.stdout)
    assert found, seen.stdout[-2000:] + seen.stderr[-2000:]
    images, broken, verdicts, forest = found.groups()
    assert int(images) >= 6 and broken == "0" and verdicts == forest == "true"
    console = [line for line in seen.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console
    shot = f"--screenshot={tmp_path / 'report.png'}"
    chromium((out / "report.html").as_uri(), shot, size="1280,2400", budget=10000)
    assert (tmp_path / "report.png").stat().st_size > 10000
