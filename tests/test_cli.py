"""The Hydra app: every config composes, impossible choices stop with one line."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import run_app
from hydra import compose, initialize_config_dir

from trip_exp.approaches import check_approach
from trip_exp.config import CONF_DIR, PROJECT_ROOT, ConfigError, options


def test_help_lists_the_groups():
    proc = run_app("--help")
    assert proc.returncode == 0
    for line in [
        "data: synthetic, trip_dataset",
        "folds: by_floor, ground_floor",
        f"fusion: {', '.join(options('fusion'))}",
        "modality: d, hha, rgb",
        "model: fcn32s_vgg16, tripnet",
        "profile: cpu, paper, smoke",
    ]:
        assert line in proc.stdout
    # The app's own page: what it is, each profile with its cost, examples.
    assert "McMahon et al., RA-L 2017" in proc.stdout
    for profile in ("smoke", "cpu", "paper"):
        assert f"\n  {profile} " in proc.stdout
    assert "Tables I and II" in proc.stdout and "s on a 2-core CPU" in proc.stdout  # its time
    assert "dry_run=true" in proc.stdout and "train.fast_path=false" in proc.stdout
    assert "python -m trip_exp -m fusion=early,mid,late_overlay,late_prop modality=d,hha" in (
        proc.stdout
    )


def valid(fusion: str, modality: str) -> bool:
    from trip_exp.approaches import check_approach
    from trip_exp.config import ConfigError

    try:
        check_approach(fusion, modality)
        return True
    except ConfigError:
        return False


VALID = [(f, m) for f in options("fusion") for m in options("modality") if valid(f, m)]


def test_the_valid_approaches_are_the_registered_ones_and_cover_table_one():
    """The approach rule admits exactly the registry's fusion/modality pairs, and those hold
    the paper's 11 rows of Table I."""
    from trip_exp.approaches import every
    from trip_exp.report.tables import paper_rows

    registered = {(a.name, m) for a in every() if not a.fixed for m in a.modalities}
    table1 = {(r.fusion, r.modality) for r in paper_rows() if r.table == "I"}
    assert set(VALID) == registered and table1 <= registered and len(table1) == 11


@pytest.mark.parametrize(("fusion", "modality"), VALID)
def test_every_approach_composes_with_every_group(fusion, modality):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for data, folds, profile in itertools.product(
            options("data"), options("folds"), options("profile")
        ):
            cfg = compose(
                "config",
                [
                    f"fusion={fusion}",
                    f"modality={modality}",
                    f"data={data}",
                    f"folds={folds}",
                    f"profile={profile}",
                ],
            )
            check_approach(cfg.fusion.name, cfg.modality.name)
            assert cfg.fusion.name == fusion and cfg.modality.name == modality
            assert cfg.profile.name == profile and cfg.folds.name == folds
            if data == "synthetic":
                assert list(cfg.data.frames) == list(cfg.profile.twin.frames)


@pytest.mark.parametrize("fusion", [f for f in options("fusion") if f != "none"])
def test_fusion_with_rgb_is_refused(fusion):
    with pytest.raises(ConfigError, match="fusion=none modality=d|hha|rgb"):
        check_approach(fusion, "rgb")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["fusion=early", "modality=rgb"], "error: fusion=early modality=rgb does not exist"),
        (["modality=rgb"], "error: fusion=late_prop modality=rgb does not exist"),
        (
            ["fusion=erly"],
            f"error: unknown fusion 'erly'; choose from: {', '.join(options('fusion'))}",
        ),
        (["-m", "fusion=none,early", "modality=rgb,d"], "error: fusion=early modality=rgb"),
        (["profile=laptop"], "error: unknown profile 'laptop'; choose from: cpu, paper, smoke"),
        (["data=trip_dataset"], "error: data.root is not set"),
        (["train.iterations=0"], "error: train.iterations must be an integer >= 1, not 0"),
        (["train.iterations=-5"], "error: train.iterations must be an integer >= 1, not -5"),
        (["train.iterations=abc"], "error: train.iterations: Value 'abc' of type 'str' could"),
        (["train.val_every=0"], "error: train.val_every must be an integer >= 1, not 0"),
        (["train.threads=abc"], "error: train.threads: Value 'abc' of type 'str' could not be"),
        (
            ["fusion=late_overlay", "fusion.combine=max"],
            "error: fusion.combine: Invalid value 'max', expected one of [probabilities, scores]",
        ),
        (["fusion=mid", "fusion.combine=max"], "error: fusion.combine: Key 'combine' not in"),
        (["fusion=mid", "fusion.at=fc7"], "error: fusion.at: Invalid value 'fc7', expected one"),
        (["optimiser.lr=-1"], "error: optimiser.lr must be a number > 0, not -1.0"),
        (["optimiser.lr_choice=mid"], "error: optimiser.lr_choice: Invalid value 'mid'"),
        (["model.init=imagenet"], "error: model.init: Invalid value 'imagenet', expected one"),
        (["data.on_bad_frame=ignore"], "error: data.on_bad_frame: Invalid value 'ignore'"),
        (["folds.val_fraction=1.5"], "error: folds.val_fraction must be a number >= 0 and <= 0.9"),
        (["train.device=3"], "error: train.device must be auto, cpu, cuda or cuda:<n>"),
        (["fusion.nme=early"], "error: fusion.nme: Key 'nme' not in 'FusionBase'"),
        (
            ["profile.width=0.1"],  # the profile's old keys say where they moved
            "error: profile.width: Key 'width' not in 'ProfileConfig' "
            "(profile.width is now model.width)",
        ),
        # A bad value anywhere in a sweep stops it before its first job (basic launcher).
        (["-m", "train.iterations=5,abc"], "error: train.iterations: Value 'abc' of type"),
        (["-m", "train.iterations=5,0"], "error: train.iterations must be an integer >= 1, not 0"),
        (["+sweep=grid_mid", "grid=huge"], "error: grid: Invalid value 'huge', expected one of"),
        # A file under a key the net does not read would start it from noise unsaid.
        (
            ["model=tripnet", "model.init=weights", "model.weights.rgb=tripnet-rgb.pt"],
            "error: tripnet reads model.weights.tripnet, which is not set; it does not read "
            "model.weights.rgb. Name its file, or start it from noise with model.init=msra",
        ),
        (
            ["-m", "+sweep=table2", "model.init=weights", "model.weights.rgb=nyud.caffemodel"],
            "error: tripnet reads model.weights.tripnet, which is not set",
        ),
    ],
)
def test_impossible_choices_stop_with_one_line(args, expected, tmp_path):
    """Before any data is read or any run is created (the store is never made)."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    proc = run_app(*args, f"tracking.uri={uri}", f"hydra.run.dir={tmp_path}/run")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(expected), proc.stderr
    assert not (tmp_path / "mlflow.db").exists()


def test_real_layout_run_names_the_missing_root(tmp_path):
    proc = run_app("data=trip_dataset", f"data.root={tmp_path / 'K2'}")
    assert proc.returncode == 2
    assert (
        proc.stderr.strip()
        == f"error: data set root {tmp_path / 'K2'} does not exist or is not a folder"
    )


def test_a_data_set_that_fails_its_checks_leaves_the_store_untouched(tmp_path):
    """An existing store with one experiment: a run on an empty data folder adds neither an
    experiment nor a run, and says why in one line."""
    import sqlite3

    import mlflow

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    mlflow.MlflowClient(uri).create_experiment("kept")
    empty = tmp_path / "K2"
    empty.mkdir()
    before = sqlite3.connect(tmp_path / "mlflow.db").execute("select count(*) from experiments")
    n_before = before.fetchone()[0]
    proc = run_app("data=trip_dataset", f"data.root={empty}", f"tracking.uri={uri}")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: no sequences under {empty}: expected sub-folders with a 'colour/'"
    ]
    db = sqlite3.connect(tmp_path / "mlflow.db")
    assert db.execute("select count(*) from experiments").fetchone()[0] == n_before
    assert db.execute("select count(*) from runs").fetchone()[0] == 0


@pytest.mark.slow
def test_default_run_prepares_twin_and_folds(tmp_path):
    """A fresh data cache: the twin is rendered once, the pretrained nets made, then reused."""
    store = f"tracking.uri=sqlite:///{tmp_path}/store/mlflow.db"
    proc = run_app("profile=smoke", store, env={"TRIP_EXP_DATA": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert "fusion=late_prop modality=hha" in proc.stdout
    for floor in [
        "groundfloorCarPark",
        "2ndFloorCarPark",
        "4thFloorApartments",
        "7thFloorApartments",
    ]:
        assert floor in proc.stdout
    (twin,) = tmp_path.glob("twin-*")
    assert (twin / "twin.json").is_file()
    assert not list(tmp_path.glob("*.partial-*"))
    made = (twin / "twin.json").stat().st_mtime_ns
    again = run_app(
        "profile=smoke", "folds=ground_floor", store, env={"TRIP_EXP_DATA": str(tmp_path)}
    )
    assert again.returncode == 0 and "groundfloorCarPark" in again.stdout
    assert (twin / "twin.json").stat().st_mtime_ns == made  # cached, not regenerated
    assert list(tmp_path.glob("twin-*")) == [twin]


@pytest.mark.parametrize("where", ["under a file", "read-only file"])
def test_a_store_that_cannot_be_written_is_named_in_seconds(tmp_path, where):
    import os
    import time

    if where == "under a file":
        (tmp_path / "afile").write_text("")
        db = tmp_path / "afile" / "mlflow.db"
        expected = f"error: tracking store {db}: {tmp_path / 'afile'} is not a folder"
    else:
        db = tmp_path / "mlflow.db"
        db.write_bytes(b"")
        db.chmod(0o444)
        expected = f"error: tracking store {db} is not writable"
    args = ["profile=smoke", f"tracking.uri=sqlite:///{db}", f"hydra.run.dir={tmp_path}/run"]
    start = time.monotonic()
    if os.geteuid() == 0 and where == "read-only file":
        # Root writes any file: run the app without the capability that lets it.
        drop = "-dac_override,-fowner"
        cmd = ["setpriv", f"--inh-caps={drop}", f"--bounding-set={drop}"]
        cmd += [sys.executable, "-m", "trip_exp", *args]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=PROJECT_ROOT)
    else:
        proc = run_app(*args)
    assert time.monotonic() - start < 30
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [expected], proc.stderr


@pytest.mark.parametrize("modality", ["rgb", "d", "hha"])
def test_late_overlay_finds_the_runs_of_the_single_modality_jobs(modality):
    """The overlay looks its inputs up by resume key: the config it derives must hash like
    the one Hydra composes for `fusion=none modality=<m>`, or every overlay retrains them."""
    from hydra import compose, initialize_config_dir

    from trip_exp.pipeline.approach import source_config
    from trip_exp.tracking.provenance import config_hash

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        overlay = compose("config", ["fusion=late_overlay", "modality=hha", "profile=smoke"])
        single = compose("config", ["fusion=none", f"modality={modality}", "profile=smoke"])
    assert config_hash(source_config(overlay, "none", modality)) == config_hash(single)


@pytest.mark.slow  # 16 s; the fast tests dry-run every sweep (test_experiment.py)
def test_a_dry_run_writes_nothing_and_estimates_each_job(tmp_path, cache):
    """No store, no Hydra folder, no status file; per job run or skip, what it implies and a
    time; a sweep total. Estimates come from runs already made on this host."""
    import os

    store = tmp_path / "store"
    uri = f"sqlite:///{store}/mlflow.db"
    args = ["profile=smoke", f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sweep"]
    sweep = ["-m", "fusion=none,late_overlay", "modality=d", *args]
    proc = run_app(*sweep, "dry_run=true", cwd=tmp_path, env=cache)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not list(tmp_path.iterdir()), "a dry run wrote files"
    lines = proc.stdout.splitlines()
    assert [line.split()[0] for line in lines if not line.startswith((" ", "dry run"))] == [
        "run",
        "run",
    ]
    assert "first runs fusion=none modality=rgb" in proc.stdout
    assert "dry run: 2 job(s), 2 to run;" in lines[-1]
    # After the colour and depth nets ran, the sweep would skip one and estimate the other.
    ran = run_app("fusion=none", "modality=d", *args, f"hydra.run.dir={tmp_path}/r", env=cache)
    assert ran.returncode == 0, ran.stderr[-2000:]
    files = sorted(str(p) for p in store.rglob("*"))
    proc = run_app(*sweep, "dry_run=true", cwd=tmp_path, env=cache)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert sorted(str(p) for p in store.rglob("*")) == files
    assert os.path.getsize(store / "mlflow.db") > 0
    # late overlay's depth net is the sweep's own (skipped) job: counted once, not again
    assert "skip fusion=none modality=d" in proc.stdout
    assert "uses none-d" not in proc.stdout
    assert "first runs fusion=none modality=d" not in proc.stdout
    assert "first runs fusion=none modality=rgb: ~" in proc.stdout
    assert "dry run: 2 job(s), 1 to run, 1 to skip; about " in proc.stdout


@pytest.mark.parametrize(("profile", "on"), [("paper", True), ("cpu", False), ("smoke", False)])
def test_system_metrics_are_on_by_default_for_the_paper_profile(profile, on):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        assert compose("config", [f"profile={profile}"]).tracking.system_metrics is on
        assert (
            compose("config", [f"profile={profile}", "tracking=server"]).tracking.system_metrics
            is on
        )


def test_a_slurm_launcher_without_slurm_says_what_to_do_in_one_line(tmp_path):
    """Hermetic: the host's own Slurm (if any) is taken off PATH; the refusing cluster is a
    fake `sbatch` beside a fake `srun` (submitit looks for both)."""
    env = {k: v for k, v in os.environ.items() if k != "SLURM_CONF"}
    env["PATH"] = os.pathsep.join(
        d for d in env["PATH"].split(os.pathsep) if not Path(d, "sbatch").exists()
    )
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp", "-m", "profile=smoke", "hydra/launcher=local_slurm"],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env=env,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "scripts/local_slurm.sh start" in proc.stderr
    assert "SLURM_CONF" in proc.stderr or "no `sbatch` on PATH" in proc.stderr

    # A cluster that refuses the jobs: sbatch's reason, not submitit's traceback.
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    sbatch = bin_dir / "sbatch"
    sbatch.write_text(
        "#!/bin/sh\necho 'sbatch: error: Batch job submission failed: Invalid partition' >&2\n"
        "exit 1\n"
    )
    sbatch.chmod(0o755)
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 1\n")
    (bin_dir / "srun").chmod(0o755)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    proc = run_app("-m", "profile=smoke", "hydra/launcher=cluster", env=env)
    assert proc.returncode == 2, proc.stderr[-2000:]
    last = proc.stderr.strip().splitlines()[-1]
    reason = "sbatch: error: Batch job submission failed: Invalid partition"
    assert last == f"error: Slurm refused the jobs: {reason}"
    assert "Traceback" not in proc.stderr


def test_a_dry_run_estimates_pretraining_from_this_hosts_pretraining_runs(tmp_path):
    """The store's finished pretraining runs of the profile on this host (any experiment)
    replace the committed figure."""
    import platform

    from mlflow import MlflowClient

    from trip_exp.app.plan import pretraining_rate

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", ["profile=smoke", f"tracking.uri={uri}"])
    from trip_exp.app.plan import known

    assert pretraining_rate(cfg) == known("smoke", "pretrain", cfg.model.name)  # no store yet
    client = MlflowClient(uri)
    exp = client.create_experiment("trip_exp-pretrain-smoke")
    for seconds, host, status in (
        (5.0, platform.node(), "FINISHED"),
        (50.0, "elsewhere", "FINISHED"),
        (70.0, platform.node(), "FAILED"),
    ):
        tags = {"level": "pretrain", "profile": "smoke", "host": host}
        run = client.create_run(exp, tags=tags)
        client.log_param(run.info.run_id, "pretrain.iterations", 100)
        client.log_metric(run.info.run_id, "train_seconds", seconds)
        client.set_terminated(run.info.run_id, status)
    assert pretraining_rate(cfg) == (pytest.approx(0.05), None)  # only this host's finished run


def test_an_unwritable_data_cache_is_named_before_any_work(tmp_path):
    """TRIP_EXP_DATA somewhere it cannot be written: one line naming the variable, and nothing
    rendered, trained or stored."""
    db = tmp_path / "mlflow.db"
    proc = run_app(
        "profile=smoke", f"tracking.uri=sqlite:///{db}", env={"TRIP_EXP_DATA": "/proc/nope"}
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: TRIP_EXP_DATA=/proc/nope: cannot write the twin and nets cache there "
        "(No such file or directory)"
    ]
    assert "rendering" not in proc.stdout + proc.stderr and not db.exists()
    dry = run_app("profile=smoke", "dry_run=true", env={"TRIP_EXP_DATA": "/proc/nope"})
    assert dry.returncode == 2 and "TRIP_EXP_DATA=/proc/nope" in dry.stderr  # no estimate
    assert "dry run:" not in dry.stdout
    fine = tmp_path / "cache" / "sub"
    ok = run_app("profile=smoke", "dry_run=true", env={"TRIP_EXP_DATA": str(fine)})
    assert ok.returncode == 0 and not (tmp_path / "cache").exists()  # a dry run makes nothing


def test_a_report_of_a_missing_store_leaves_no_file(tmp_path):
    import subprocess
    import sys

    db = tmp_path / "nope.db"
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp.report", "--tracking-uri", f"sqlite:///{db}",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=PROJECT_ROOT,
    )  # fmt: skip
    assert proc.returncode == 2 and f"no MLflow store at {db}" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []
