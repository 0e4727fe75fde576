"""Provenance in process: what the resume key and the data digest see and what they ignore,
and what a run's tags and params record (no app subprocess needed)."""

from __future__ import annotations

import os

import torch
from helpers import composed

from trip_exp.tracking import provenance


def test_the_data_digest_follows_the_bytes_not_the_file_times(tmp_path):
    root = tmp_path / "set"
    (root / "a").mkdir(parents=True)
    (root / "a" / "f.bin").write_bytes(b"12345")
    (root / "g.bin").write_bytes(b"x")
    first = provenance.data_digest(root)
    os.utime(root / "g.bin", ns=(1, 1))  # touched: the cache misses, the digest is the same
    assert provenance.data_digest(root) == first
    (root / "a" / "f.bin").write_bytes(b"12346")  # same size, one byte
    changed = provenance.data_digest(root)
    assert changed != first
    (root / "a" / "f.bin").rename(root / "a" / "h.bin")  # same bytes, another name
    assert provenance.data_digest(root) not in (first, changed)


def test_the_resume_key_changes_with_config_data_and_weights_only(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "f").write_text("1")
    weights = tmp_path / "hha.pt"
    torch.save({"w": torch.zeros(2)}, weights)
    init = ["model.init=weights", f"model.weights.hha={weights}"]
    key = provenance.resume_key(composed(*init), [data])
    # Where a job logs and whether it reruns are not what it computes.
    same = composed(*init, "tracking.experiment=other", "resume=false")
    assert provenance.resume_key(same, [data]) == key
    assert provenance.resume_key(composed(*init, "seed=1"), [data]) != key
    (data / "f").write_text("2")
    moved = provenance.resume_key(composed(*init), [data])
    assert moved != key
    torch.save({"w": torch.ones(2)}, weights)
    assert provenance.resume_key(composed(*init), [data]) != moved


def test_the_resume_key_and_tags_follow_only_the_files_a_net_reads(tmp_path):
    """One command line names every net's file (dvc.yaml's table2 stage): TripNet's file
    changing leaves a colour FCN's resume key and tags as they were; its own file does not."""
    from trip_exp.approaches import checkpoint_files
    from trip_exp.tracking.fold_runs import weight_tags

    files = {k: tmp_path / f"{k}.pt" for k in ("rgb", "tripnet")}
    for path in files.values():
        torch.save({"w": torch.zeros(2)}, path)
    named = ["model.init=weights", *(f"model.weights.{k}={p}" for k, p in files.items())]
    colour = composed("fusion=none", "modality=rgb", *named)
    key = provenance.resume_key(colour, [])
    assert set(weight_tags(checkpoint_files(colour))) == {"weights.rgb", "weights_digest.rgb"}
    torch.save({"w": torch.ones(2)}, files["tripnet"])
    assert provenance.resume_key(colour, []) == key
    torch.save({"w": torch.ones(2)}, files["rgb"])
    assert provenance.resume_key(colour, []) != key


def test_params_leave_out_how_the_job_ran_and_redact_credentials():
    cfg = composed("tracking.uri=http://alice:s3cret@mlflow-host:5000")
    params = provenance.flat_params(cfg)
    assert "fusion.name" in params and "optimiser.lr" in params
    assert not any(k.startswith(("tracking.", "hydra.")) for k in params)
    assert "s3cret" not in " ".join(params.values())
    assert provenance.redact("http://alice:s3cret@host/x") == "http://***@host/x"


def test_a_runs_tags_name_the_code_data_libraries_and_cpu(tmp_path):
    (tmp_path / "f").write_text("1")
    cfg = composed()
    chash = provenance.config_hash(cfg)
    git = {"commit": "abc", "dirty": "false"}
    tags = provenance.provenance_tags(cfg, [tmp_path], git, chash, "key")
    assert tags["config_hash"] == chash and tags["data_digest"] == provenance.data_digest(tmp_path)
    assert tags["mlflow.source.git.commit"] == "abc" and tags["seed"] == "0"
    assert tags["version.torch"].startswith("2.13") and tags["host.cpu.isa"]
    assert len(tags["code_fingerprint"]) == 16


def test_a_run_at_another_thread_count_or_kernel_level_is_another_run(tmp_path, monkeypatch):
    """A thread count changes a net's bits (the order of its reductions), and so does the
    kernels' instruction-set level: a finished run is not reused across either, nor across
    another lock of the libraries. `os.cpu_count()` stands for torch's default count."""
    data = tmp_path / "data"
    data.mkdir()
    one = provenance.resume_key(composed("train.threads=1"), [data])
    assert provenance.resume_key(composed("train.threads=2"), [data]) != one
    assert provenance.resume_key(composed("train.threads=1"), [data]) == one
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert provenance.resume_key(composed(), [data]) == one  # the default is one per core
    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "default")
    assert provenance.resume_key(composed("train.threads=1"), [data]) != one
    monkeypatch.delenv("ATEN_CPU_CAPABILITY")
    monkeypatch.setenv("MKL_CBWR", "AUTO")  # MKL's code path: another sum order
    assert provenance.resume_key(composed("train.threads=1"), [data]) != one
    monkeypatch.delenv("MKL_CBWR")
    lock = tmp_path / "requirements.lock"
    lock.write_text("torch==0.0\n")
    monkeypatch.setattr(provenance, "PROJECT_ROOT", tmp_path)
    assert provenance.resume_key(composed("train.threads=1"), [data]) != one
