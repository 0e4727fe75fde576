"""The dry run's rates file: `python -m trip_exp.tools.rates` writes it from a store's finished
runs (carrying over what the store cannot tell), the dry run reads it, an approach it has no
rate for gets the slowest known one with a note, and `app/plan.py` names no approach."""

from __future__ import annotations

import ast
import json
import platform
import shutil
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from trip_exp.app import plan
from trip_exp.config import CONF_DIR
from trip_exp.tools import rates

T0 = 1_797_000_000_000  # 2026-12-11 14:40 UTC, ms: the runs' clock, so their wall times are known
NODE = platform.node()


def composed(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", list(overrides))


def job_run(client, exp, approach: dict, folds: list[float], span_s: tuple, **more):
    """An approach run of 1000 iterations (`more`: its own tags) with a FINISHED fold run per
    `folds` train_seconds and a FAILED one, from `span_s[0]` to `span_s[1]` s after T0."""
    tags = {"profile": "cpu", "host": NODE, "mlflow.source.git.commit": "abc123"} | approach
    parent = client.create_run(
        exp, start_time=T0 + span_s[0] * 1000, tags=tags | {"level": "approach"} | more
    ).info.run_id
    client.log_param(parent, "train.iterations", 1000)
    client.log_param(parent, "train.threads", 1)
    for seconds, status in [(s, "FINISHED") for s in folds] + [(900.0, "FAILED")]:
        fold = tags | {"level": "fold", "mlflow.parentRunId": parent}
        child = client.create_run(exp, start_time=T0 + span_s[0] * 1000, tags=fold).info.run_id
        client.log_metric(child, "train_seconds", seconds)
        client.set_terminated(child, status, end_time=T0 + span_s[1] * 1000)
    client.set_terminated(parent, "FINISHED", end_time=T0 + span_s[1] * 1000)


@pytest.fixture
def store(tmp_path):
    """Two jobs side by side (mid-d, early-hha), one pretrained TripNet net after them, and
    runs that measure nothing: another host's, a reopened one, a FAILED fold (in job_run)."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = MlflowClient(uri)
    exp = client.create_experiment("dvc-cpu")
    mid = {"model": "fcn32s_vgg16", "fusion": "mid", "modality": "d"}
    early = {"model": "fcn32s_vgg16", "fusion": "early", "modality": "hha"}
    job_run(client, exp, mid, [40.0, 44.0], (0, 100))  # 0.042 s/iteration, 16 s beyond
    job_run(client, exp, early, [30.0], (10, 90))  # 0.030, 50 s beyond
    job_run(client, exp, early | {"host": "elsewhere"}, [300.0], (0, 900))
    job_run(client, exp, early, [300.0], (0, 90_000), attempts="2")  # its folds count, not its span
    pre = client.create_experiment("dvc-pretrain-cpu")
    tags = {"level": "pretrain", "profile": "cpu", "host": NODE, "model": "tripnet"}
    run = client.create_run(pre, start_time=T0 + 200_000, tags=tags).info.run_id
    client.log_param(run, "pretrain.iterations", 200)
    client.log_metric(run, "train_seconds", 80.0)  # 0.4 s/iteration, 20 s beyond
    client.set_terminated(run, "FINISHED", end_time=T0 + 300_000)
    return uri


def write(uri: str, out, *more: str) -> dict:
    assert rates.main(["--tracking-uri", uri, "--profile", "cpu", "--out", str(out), *more]) == 0
    return json.loads(out.read_text())["profiles"]["cpu"]


def test_the_command_writes_the_stores_rates_and_carries_over_the_rest(store, tmp_path):
    out = tmp_path / "rates.json"
    shutil.copy(plan.RATES_FILE, out)
    seed = json.loads(out.read_text())["profiles"]["cpu"]
    cpu = write(store, out)
    assert cpu["store"] == store and cpu["host"] == NODE and cpu["commits"] == ["abc123"]
    assert cpu["date"] == "2026-12-11" and cpu["launch"] == "2 jobs x 1 thread"
    assert cpu["cpu"]["model"] and cpu["cpu"]["isa"] and "flags" in cpu["cpu"]
    assert cpu["experiments"] == ["dvc-cpu", "dvc-pretrain-cpu"]
    train, pre, over = cpu["train"], cpu["pretrain"], cpu["overhead"]
    # The reopened run's folds are fold runs like any; the other host's and FAILED ones are not.
    assert train["mid"] == {"seconds": 0.042, "source": "measured", "runs": 2}
    assert train["early"] == {"seconds": 0.165, "source": "measured", "runs": 2}
    assert pre["tripnet"] == {
        "seconds": 0.4,
        "source": "measured",
        "runs": 1,
        "launch": "1 job at a time",
    }
    assert over["job"]["seconds"] == 33.0 and over["job"]["runs"] == 2  # (16 + 50) / 2
    assert over["pretrain_net"]["seconds"] == 20.0
    for section, name in (
        ("train", "none"),
        ("pretrain", "fcn32s_vgg16"),
        ("overhead", "twin_frame"),
    ):
        kept = seed[section][name]  # kept, saying where it came from
        assert cpu[section][name]["seconds"] == kept["seconds"]
        carried = kept["source"].startswith("carried over from")
        origin = kept["source"] if carried else f"carried over from {seed['date']}, "
        assert cpu[section][name]["source"].startswith(origin)
    smoke = json.loads(out.read_text())["profiles"]["smoke"]
    assert smoke == json.loads(plan.RATES_FILE.read_text())["profiles"]["smoke"]

    # Measured again where the fold runs are not: their rates are carried over, dated.
    again = write(store, out, "--experiment", "nothing-here")
    assert again["train"]["mid"]["seconds"] == 0.042
    source = again["train"]["mid"]["source"]
    assert source.startswith("carried over from 2026-12-11, ") and "2 jobs x 1 thread" in source
    assert again["launch"] == "1 job at a time" and again["pretrain"]["tripnet"]["runs"] == 1


def test_the_command_refuses_a_store_with_nothing_to_measure(store, tmp_path, capsys):
    out = tmp_path / "rates.json"
    args = ["--tracking-uri", store, "--out", str(out), "--host", "nobody"]
    assert rates.main(args) == 2 and not out.exists()
    assert "no FINISHED runs of profile cpu on host nobody" in capsys.readouterr().err
    assert rates.main(["--tracking-uri", f"sqlite:///{tmp_path}/none.db"]) == 2


def test_the_dry_run_uses_the_files_rates(store, tmp_path, monkeypatch):
    out = tmp_path / "rates.json"
    shutil.copy(plan.RATES_FILE, out)
    write(store, out)
    monkeypatch.setattr(plan, "RATES_FILE", out)
    nowhere = f"tracking.uri=sqlite:///{tmp_path}/none.db"  # no store: the file's rates
    twin = "data.root=data/twin"  # the committed twin: nothing to render first
    cfg = composed("fusion=mid", "modality=d", "profile=cpu", nowhere, "model.init=msra", twin)
    lines, seconds, _ = plan.job_plan(cfg, set())
    assert seconds == pytest.approx(0.042 * int(cfg.train.iterations) * 4 + 33.0)
    assert not any("no measured" in line for line in lines)
    tripnet = composed("model=tripnet", "profile=cpu", nowhere)
    assert plan.pretraining_rate(tripnet) == (0.4, None)


def test_an_approach_without_a_rate_gets_the_slowest_known_and_the_plan_says_so(
    tmp_path, monkeypatch
):
    data = json.loads(plan.RATES_FILE.read_text())
    cpu = data["profiles"]["cpu"]
    del cpu["train"]["mid"], cpu["pretrain"]["tripnet"]
    slowest = max(e["seconds"] for e in cpu["train"].values())
    out = tmp_path / "rates.json"
    out.write_text(json.dumps(data))
    monkeypatch.setattr(plan, "RATES_FILE", out)
    nowhere = f"tracking.uri=sqlite:///{tmp_path}/none.db"
    cfg = composed("fusion=mid", "modality=d", "profile=cpu", nowhere, "model.init=msra")
    lines, seconds, _ = plan.job_plan(cfg, set())
    note = "no measured training rate for mid (cpu profile), assumed the slowest known: "
    assert any(line.startswith(note) and f"{slowest:g} s per iteration" in line for line in lines)
    assert seconds >= slowest * int(cfg.train.iterations) * 4
    rate, said = plan.pretraining_rate(composed("model=tripnet", "profile=cpu", nowhere))
    assert rate == cpu["pretrain"]["fcn32s_vgg16"]["seconds"]
    assert said.startswith("no measured pretraining rate for tripnet (cpu profile)")
    assert plan.known("paper", "train", "mid") == (None, None)  # no rates at all: unknown


def test_the_plan_names_no_approach():
    """Its rates come keyed from the file and the registry: adding an approach edits neither."""
    from trip_exp.approaches import names

    tree = ast.parse(Path(plan.__file__).read_text())
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    assert not strings & set(names())
