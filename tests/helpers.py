"""Shared test helpers: a tiny data set in the real on-disk layout, and the app, MLflow's
server and UI started in subprocesses. Imported by the tests; conftest.py holds the fixtures."""

from __future__ import annotations

import itertools
import os
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest  # start_mlflow fails a test with pytest.fail
import scipy.io

H, W = 12, 16
SEQS = (
    "2016-08-12-10-09-26_groundfloorCarPark",
    "2016-08-12-10-24-02_2ndFloorCarPark",
    "2016-08-12-10-36-59_4thFloorApartments",
)


def object_struct(masks: list[np.ndarray]) -> np.ndarray:
    """A MATLAB struct array like the labelling tool's: the masks in the third field, under
    names the reader must not rely on."""
    objs = np.zeros((1, len(masks)), dtype=[("label", "O"), ("poly", "O"), ("segm", "O")])
    for i, m in enumerate(masks):
        objs[0, i] = ("trip", np.zeros((4, 2)), m.astype(np.uint8))
    return objs


def write_frame(
    seq: Path,
    idx: str,
    stamp: str,
    *,
    masks=None,
    size=(H, W),
    hha=False,
    struct=True,
    depth_mm=None,
) -> dict[str, Path]:
    h, w = size
    rng = np.random.default_rng(zlib.crc32(f"{seq.name}/{idx}".encode()))
    for sub in ("colour", "depth", "labels"):
        (seq / sub).mkdir(parents=True, exist_ok=True)
    if masks is None:
        a = np.zeros((h, w), bool)
        a[2:5, 3:7] = True
        b = np.zeros((h, w), bool)
        b[8:10, 10:14] = True
        masks = [a, b]
    labels = np.zeros((h, w), np.uint8)
    for m in masks:
        labels[m] = 1
    paths = {
        "colour": seq / "colour" / f"colourimg_{idx}_{stamp}.png",
        "depth": seq / "depth" / f"depthimg_{idx}_{stamp}.png",
        "label": seq / "labels" / f"colourimg_{idx}_{stamp}_objects.mat",
    }
    cv2.imwrite(str(paths["colour"]), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    if depth_mm is None:
        depth_mm = rng.integers(500, 4500, (h, w)).astype(np.uint16)
        depth_mm[0, :4] = 0
    cv2.imwrite(str(paths["depth"]), depth_mm)
    content = {"binary_labels": labels}
    if struct:
        content["objects"] = object_struct(masks)
    scipy.io.savemat(paths["label"], content)
    if hha:
        (seq / "HHA").mkdir(exist_ok=True)
        paths["hha"] = seq / "HHA" / f"HHAimg_{idx}_{stamp}.png"
        cv2.imwrite(str(paths["hha"]), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    return paths


def make_dataset(root: Path, frames=(3, 2, 2), hha=False) -> dict[str, list[dict]]:
    """Sequences with ``frames`` frames each, two labelled objects per frame."""
    written = {}
    for s, n in zip(SEQS, frames, strict=False):
        written[s] = [
            write_frame(root / s, f"{100 + 15 * i:04d}-{i + 1}", f"14709605{i:02d}", hha=hha)
            for i in range(n)
        ]
    return written


OUTPUTS: list = []  # the session's folder for Hydra's output folders (private_hydra_outputs)


def hermetic(args) -> list[str]:
    """`args` with Hydra's output folders under the session's temporary folder, unless they
    name their own: a test's job never writes `outputs/` or `multirun/` in the project."""
    args = list(args)
    base = OUTPUTS[0] / f"job{next(_COUNT)}" if OUTPUTS else None
    if base is not None and "--help" not in args and "-h" not in args:
        for key in ("hydra.run.dir", "hydra.sweep.dir"):
            if not any(a.startswith(f"{key}=") for a in args):
                args.append(f"{key}={base}/{key.split('.')[1]}")
    return args


_COUNT = itertools.count()


def run_app(*args, env=None, cwd=None, **kw):
    """`python -m trip_exp ARGS` from the project root (unless `cwd`), with extra environment
    variables and Hydra's output folders in a temporary folder (`hermetic`)."""
    import os
    import subprocess
    import sys

    from trip_exp.config import PROJECT_ROOT

    return subprocess.run(
        [sys.executable, "-m", "trip_exp", *hermetic(args)],
        capture_output=True,
        text=True,
        cwd=cwd or PROJECT_ROOT,
        env={**os.environ, **(env or {})},
        **kw,
    )


def start_app(*args, env=None, cwd=None, **kw):
    """`python -m trip_exp ARGS` started in the background (from the project root unless
    `cwd`), its output piped as text."""
    import os
    import subprocess
    import sys

    from trip_exp.config import PROJECT_ROOT

    return subprocess.Popen(
        [sys.executable, "-m", "trip_exp", *hermetic(args)],
        cwd=cwd or PROJECT_ROOT,
        env={**os.environ, **(env or {})},
        stdout=kw.pop("stdout_file", subprocess.PIPE),
        stderr=kw.pop("stderr", subprocess.PIPE),
        text=True,
        **kw,
    )


def start_mlflow(command: str, *args: str):
    """`mlflow server|ui ARGS` on a free 127.0.0.1 port, one worker, in a session of its own;
    (process, url) once it answers /health."""
    import os
    import signal
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mlflow",
            command,
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
            *args,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 90
    while time.time() < deadline:
        try:
            urllib.request.urlopen(f"{url}/health", timeout=2)
            return proc, url
        except OSError:
            time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"mlflow {command} did not start")


def stop_mlflow(proc) -> None:
    """SIGTERM to the server's process group, SIGKILL to what is left after 10 s: a slow
    shutdown never turns a passed test into an error."""
    import os
    import signal
    import subprocess

    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(10)
            return
        except subprocess.TimeoutExpired:
            continue


def composed(*overrides):
    """The app's config for the smoke profile from noise, with `overrides`, in process."""
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", ["profile=smoke", "model.init=msra", *overrides])


def unpinned_environment(**extra: str) -> dict[str, str]:
    """This process's environment without trip_exp's kernel pins or the level's variable, so a
    subprocess pins (or not) as a fresh shell would; `extra` on top."""
    from trip_exp import kernels

    env = {k: v for k, v in os.environ.items() if k not in kernels.PINS["avx2"]}
    env.pop(kernels.VARIABLE, None)
    return env | extra
