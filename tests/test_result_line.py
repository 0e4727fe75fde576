"""The line between result code and plumbing, tested both ways in a scratch copy of the
project: an edit to a plumbing file (a run note's words, an artifact's name, a progress line)
leaves every experiment's resume key and `dvc status` as they were, and an edit to a result
file moves them. Each edit checks that its file and its text exist, so a moved file fails
the test instead of passing it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from trip_exp.config import PROJECT_ROOT

PLUMBING_EDITS = [
    ("trip_exp/tracking/notes.py", "Reproduces Table", "Reproduces (reworded) Table"),
    ("trip_exp/tracking/fold_runs.py", '"predictions.npz"', '"test_predictions.npz"'),
    ("trip_exp/progress.py", "'~3 min' left", "'~3 min' still left"),
]
RESULT_EDIT = ("trip_exp/training/loop.py", "ROLES = (", "ROLES = (  # one changed line\n")
# One job of each kind of stage: two streams, one stream, a net of its own, a combining one.
JOBS = [
    ["fusion=late_prop", "modality=hha"],
    ["fusion=none", "modality=d"],
    ["model=tripnet"],
    ["fusion=late_overlay", "modality=d"],
]
KEYS = """
import json
from hydra import compose, initialize_config_dir
from trip_exp.config import CONF_DIR
from trip_exp.tracking.provenance import input_roots, resume_key
keys = []
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    for job in {jobs}:
        nets = [f"model.weights.{{k}}=data/pretrained/{{f}}" for k, f in (("rgb", "rgb.pt"),
                ("hha", "hha.pt"), ("d", "d.pt"), ("tripnet", "tripnet-rgb.pt"))]
        cfg = compose("config", [*job, "model.init=weights", "data.root=data/twin",
                                 "data.hha_root=data/hha", "train.threads=1", *nets])
        keys.append(resume_key(cfg, input_roots(cfg, cfg.data.root)))
print(json.dumps(keys))
"""
IGNORED = shutil.ignore_patterns(
    *(".git", "mlflow.db*", "outputs", "multirun", "mlruns", ".locks", "reports"),
    *("__pycache__", ".pytest_cache", ".ruff_cache", "*.egg-info"),
)


def edit(root: Path, path: str, old: str, new: str) -> None:
    file = root / path
    assert file.is_file(), f"{path} is gone: the test names a file that no longer exists"
    text = file.read_text()
    assert old in text, f"{path} no longer says {old!r}"
    file.write_text(text.replace(old, new, 1))


def sh(root: Path, *args: str) -> str:
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PYTHONPATH": str(root)}
    proc = subprocess.run(args, cwd=root, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def state(root: Path) -> tuple[list[str], dict]:
    """The resume keys of `JOBS`, and `dvc status` of the stages that train or combine."""
    keys = json.loads(sh(root, sys.executable, "-c", KEYS.format(jobs=JOBS)).splitlines()[-1])
    status = json.loads(sh(root, sys.executable, "-m", "dvc", "status", "--json") or "{}")
    return keys, {k: v for k, v in status.items() if k != "report"}


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("line") / "project"
    shutil.copytree(PROJECT_ROOT, root, ignore=IGNORED, symlinks=True)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    sh(root, "git", "init", "-q")
    sh(root, *git, "add", "-A")
    sh(root, *git, "commit", "-qm", "scratch")
    return root


def test_a_plumbing_edit_reruns_nothing_and_a_result_edit_reruns(scratch):
    before = state(scratch)
    for path, old, new in PLUMBING_EDITS:
        edit(scratch, path, old, new)
    assert state(scratch) == before
    edit(scratch, *RESULT_EDIT)
    keys, status = state(scratch)
    assert all(k != b for k, b in zip(keys, before[0], strict=True))
    stale = {s for s, why in status.items() if "trip_exp/training" in json.dumps(why)}
    assert {"pretrain", "table1@late_prop", "table2"} <= stale
