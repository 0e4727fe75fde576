"""`python -m trip_exp.tools.timeline`: a pipeline's stages from its runs' own times, with the
core time each left idle."""

from __future__ import annotations

import json

from mlflow.tracking import MlflowClient

from trip_exp.tools import timeline

T0 = 1_700_000_000_000  # ms


def run(client, experiment_id, name, start_s, end_s, threads, key="train.threads", model=None):
    r = client.create_run(experiment_id, start_time=T0 + start_s * 1000, run_name=name)
    client.log_param(r.info.run_id, key, str(threads))
    if model:
        client.log_param(r.info.run_id, "model.name", model)
    client.set_terminated(r.info.run_id, end_time=T0 + end_s * 1000)
    return r.info.run_id


def test_stages_spans_and_idle_cores(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = MlflowClient(uri)
    pre = client.create_experiment("dvc-pretrain-cpu")
    cpu = client.create_experiment("dvc-cpu")
    # TripNet's net first, the FCNs' beside it: the depth net alone at the end, a core idle 60 s
    run(client, pre, "pretrain-alexnet", 0, 90, 1, "runtime.threads", model="alexnet")
    run(client, pre, "pretrain-rgb", 0, 60, 1, "runtime.threads")
    run(client, pre, "pretrain-hha", 90, 150, 1, "runtime.threads")
    run(client, pre, "pretrain-d", 60, 120, 1, "runtime.threads")
    jobs = [run(client, cpu, f"none-d-{i}", 300 + 60 * i, 360 + 60 * i, 1) for i in range(3)]
    receipts = tmp_path / "runs"
    receipts.mkdir()
    (receipts / "none.json").write_text(json.dumps({"jobs": [{"run_id": j} for j in jobs]}))
    (receipts / "mid.json").write_text(json.dumps({"jobs": [{"run_id": "0" * 32}]}))  # elsewhere
    rows = timeline.stages(client, receipts, "dvc-pretrain-cpu", cores=2)
    assert [r["stage"] for r in rows] == ["pretrain", "none"]
    pretrain, none = rows
    assert (pretrain["jobs"], pretrain["span"], pretrain["run_time"]) == (4, 150, 270)
    assert pretrain["idle"] == 30  # 150 s x 2 cores - 270 s of runs at 1 thread
    assert (none["jobs"], none["span"], none["idle"]) == (3, 180, 180)  # one job at a time
    argv = ["--tracking-uri", uri, "--receipts", str(receipts), "--cores", "2"]
    assert timeline.main(argv) == 0
    out = capsys.readouterr().out
    assert "| pretrain | 2.5 | 4 | 4.5 | 0.5 |  |" in out
    assert "| none | 3.0 | 3 | 3.0 | 3.0 | 2.5 |" in out
    assert "first run to last: 8.0 min" in out


def test_a_missing_store_is_named_and_not_made(tmp_path, capsys):
    db = tmp_path / "none.db"
    assert timeline.main(["--tracking-uri", f"sqlite:///{db}"]) == 2
    assert str(db) in capsys.readouterr().err and not db.exists()
