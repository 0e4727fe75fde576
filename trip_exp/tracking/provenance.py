"""What a run is and where it came from: the config hash and resume key (config, data, code,
starting weights), the git state, content digests of data and checkpoints, library versions,
the config as params (credentials redacted), and the host, process and Slurm job of a run."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import subprocess
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from trip_exp.config import PROJECT_ROOT
from trip_exp.locking import cache_dir

from .environment import cpu, kernel_level, mkl_path

# Keys that say where or how a run is done, not what it computes: left out of the hash.
UNHASHED = ("tracking", "resume", "dry_run", "receipt", "hydra", "grid", "grids")
# Ditto inside `train`: the device is a setting of where (the resume key's `runtime` part
# records what it changes); the thread count enters the key there too.
UNHASHED_TRAIN = ("device", "threads")
# Where the twin is cached is not what it is (its parameters are hashed; the run records the
# data set's content digest).
UNHASHED_DATA = ("cache_dir",)


# --- provenance ------------------------------------------------------------------------------


def hashed_config(cfg: DictConfig) -> dict:
    data = OmegaConf.to_container(cfg, resolve=True)
    for key in UNHASHED:
        data.pop(key, None)
    for key in UNHASHED_TRAIN:
        data.get("train", {}).pop(key, None)
    for key in UNHASHED_DATA:
        data.get("data", {}).pop(key, None)
    return data


def config_hash(cfg: DictConfig) -> str:
    text = json.dumps(hashed_config(cfg), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sources_of(approach) -> tuple[str, ...]:
    """The approaches whose nets a combining approach reads (late overlay: `none`)."""
    if approach.sources is None:
        return ()
    pairs = approach.sources(approach.modalities[0]).values()
    return tuple(dict.fromkeys(fusion for fusion, _ in pairs))


def result_files(cfg: DictConfig) -> tuple[str, ...]:
    """The result code of the config's approach (`result_code.approach_code`)."""
    from trip_exp.approaches import of
    from trip_exp.result_code import approach_code

    approach = of(cfg)
    return approach_code(approach.name, sources_of(approach))


def code_fingerprint(paths: tuple[str, ...]) -> str:
    """sha256 over the named source files (folders: their .py files), 16 hex digits."""
    base = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for name in paths:
        path = base / name
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(base)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def resume_key(cfg: DictConfig, roots: list[Path]) -> str:
    """What a finished run is reused for: the same config hash, data (the content digest of
    every input folder), code (the approach's `result_code.approach_code`, and the
    pretraining code when its nets are pretrained on demand), starting weights (the
    content digest of each file its streams read) and the `runtime` that changes bits."""
    from trip_exp.approaches import checkpoint_files
    from trip_exp.result_code import PRETRAIN

    init = cfg.model.get("init")
    weights = {}
    if init == "weights":  # the files its streams read, not every one the command names
        for source, path in checkpoint_files(cfg).items():
            if path and Path(path).is_file():
                weights[source] = file_digest(Path(path))
    code = result_files(cfg)
    if init == "twin":
        code = tuple(dict.fromkeys(code + PRETRAIN))
    parts = {
        "config": config_hash(cfg),
        "data": [data_digest(r) for r in roots],
        "code": code_fingerprint(code),
        "weights": weights,
        "runtime": runtime(cfg),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


def fold_hash(key: str, fold_name: str) -> str:
    """A fold run's own hash or resume key, from its approach run's."""
    return hashlib.sha256(f"{key}/{fold_name}".encode()).hexdigest()[:16]


def runtime(cfg: DictConfig) -> dict[str, str]:
    """What changes a net's bits beside its config, data, code and weights: the torch thread
    count (a reduction's order), the kernels' instruction-set level and MKL's code path, and
    the locked library versions (`requirements.lock`'s digest). A run made under another of
    these is another run."""
    lock = PROJECT_ROOT / "requirements.lock"
    threads = cfg.train.get("threads") or os.cpu_count()  # torch's default: one per core
    return {
        "threads": str(threads),
        "kernels": kernel_level(),
        "mkl_cbwr": mkl_path(),
        "lock": file_digest(lock) if lock.is_file() else "none",
    }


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


def provenance_tags(
    cfg: DictConfig, roots: list[Path], git: dict, chash: str, key: str
) -> dict[str, str]:
    """`roots`: the data set, then any folder of derived inputs (`input_roots`)."""
    from trip_exp.approaches import run_name

    digests = [data_digest(r) for r in roots]
    digest = (
        digests[0] if len(digests) == 1 else hashlib.sha256("".join(digests).encode()).hexdigest()
    )
    tags = {
        "config_hash": chash,
        "resume_key": key,
        "code_fingerprint": code_fingerprint(result_files(cfg)),
        "mlflow.source.git.commit": git["commit"],
        "mlflow.source.git.dirty": git["dirty"],
        "mlflow.source.name": "python -m trip_exp",
        "mlflow.source.type": "LOCAL",
        "mlflow.user": _user(),
        "data_digest": digest,
        "data_root": str(roots[0]),
        "seed": str(cfg.seed),
        "approach": run_name(cfg),  # its seeds' runs share it: group by it in the UI
        "fusion": cfg.fusion.name,
        "modality": cfg.modality.name,
        "model": cfg.model.name,
        "profile": cfg.profile.name,
        "folds": cfg.folds.name,
    }
    tags.update({f"version.{k}": v for k, v in library_versions().items()})
    tags.update({f"host.cpu.{k}": v for k, v in cpu().items()})  # the kernels the nets got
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
    """The server login when there is one (who the run belongs to there), else the OS user."""
    import getpass

    if login := os.environ.get("MLFLOW_TRACKING_USERNAME"):
        return login
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (some containers)
        return str(os.getuid())
