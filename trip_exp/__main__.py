"""``python -m trip_exp [overrides]``: one approach of the paper over its folds (Hydra app).

Composes fusion x modality, model, optimiser, data, folds, profile and tracking; runs
`experiment.run` and prints the fold and mean metrics. In a multirun a failing job is
recorded (FAILED in MLflow, listed at the end of the sweep) and the other jobs go on.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from .app.callbacks import STATUS_FILE, SWEEP_JOBS
from .app.stopping import Killed, exit_killed, follow_parent, stop_on_signals
from .approaches import approach_name, check_choices, check_config, checkpoint_files
from .config import ConfigError, check_command_line, check_launcher, check_overrides, run_app
from .data import check_data_set
from .errors import USER_EXIT, UserError
from .scoring.metrics import METRICS


def show_result(cfg: DictConfig, outcome, uri: str) -> None:
    from .progress import print_block
    from .tracking.store import browse_lines, experiment_name

    if outcome.status == "SKIPPED":
        return
    # The names MLflow shows; MLflow holds fractions, the table percent (like the paper's).
    lines = ["", f"{'% (fold: its max-F1 point)':<30}" + "".join(f"{n:>13}" for n in METRICS)]
    # Not the mean of the rows above: the folds' curves are averaged at every threshold and
    # the one threshold with the highest mean F1 is shown (Table I's definition).
    rows = [*outcome.folds, ("fold-averaged curve, max F1", outcome.points["max_f1"])]
    if outcome.trivial:
        rows.append(("everything-is-trip predictor", outcome.trivial))
    for fold, p in rows:
        lines.append(f"{fold:<30}" + "".join(f"{100 * p[m]:>13.1f}" for m in METRICS))
    lines += ["", f"run {outcome.run_id} in experiment {experiment_name(cfg)}"]
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN:  # a sweep says how to browse once, at its end
        print("\n".join(lines + browse_lines(uri, outcome.experiment_id)))
        return
    print_block("\n".join(lines), Path(hc.sweep.dir))  # never split by the sweep's own line


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    status: dict = {"overrides": list(hc.overrides.task)}
    out = Path(hc.runtime.output_dir) / STATUS_FILE
    stop_on_signals()
    follow_parent()
    plain_log_lines()
    try:
        job(cfg, hc, status, out)
    except Killed as err:  # the runs it had open ended KILLED; no receipt is written
        out.write_text(json.dumps(status | {"status": "KILLED", "error": str(err)}))
        exit_killed(err)


def plain_log_lines() -> None:
    """Our log records as plain lines, like every other line a job prints (Hydra's own format
    puts a time stamp and the logger's name before each)."""
    import logging

    for handler in logging.getLogger().handlers:
        handler.setFormatter(logging.Formatter("%(message)s"))


def job(cfg: DictConfig, hc, status: dict, out: Path) -> None:
    """One job: the checks that need no store, then skip, dry-run or run it; its outcome in
    `out` (the sweep's end reads them), a single job's failure as its exit code."""
    from .tracking.runs import already_finished, finished_line
    from .tracking.store import tracking_failure, tracking_uri

    multirun = hc.mode == RunMode.MULTIRUN
    try:
        preflight(cfg)
    except UserError as err:
        return failed(out, status, str(err), USER_EXIT, multirun)
    if cfg.dry_run:
        return print_dry_run(cfg)
    if cfg.train.threads:
        import torch

        torch.set_num_threads(int(cfg.train.threads))
    try:
        done = already_finished(cfg)
    except Exception as err:
        if (failure := tracking_failure(err, tracking_uri(cfg))) is None:
            raise
        return failed(out, status, str(failure), USER_EXIT, multirun)
    if done is not None:  # before torch and the data are loaded: a repeated sweep is quick
        run_id, run_name = done
        print(finished_line(run_name, run_id))
        out.write_text(json.dumps(status | {"status": "SKIPPED", "run_id": run_id}))
        return None
    code = run_job(cfg, status)
    out.write_text(json.dumps(status))
    if code and not multirun:
        sys.exit(code)
    return None


def check_job(cfg: DictConfig) -> None:
    """The approach rule (`check_config`), and no net started from noise by a mistaken key:
    `model.init=weights` naming files, none of them one the net reads (TripNet reads
    `model.weights.tripnet`, not the colour FCN's `rgb`). Noise is `model.init=msra`."""
    check_config(cfg)
    if cfg.model.get("init") != "weights":
        return
    named = [k for k, v in dict(cfg.model.get("weights") or {}).items() if v]
    reads = checkpoint_files(cfg)  # the keys its streams read, and their files
    if named and reads and not any(reads.values()):
        raise ConfigError(
            f"{approach_name(cfg)} reads {' / '.join(f'model.weights.{k}' for k in reads)}, which "
            f"is not set; it does not read {', '.join(f'model.weights.{k}' for k in named)}. "
            "Name its file, or start it from noise with model.init=msra"
        )


def preflight(cfg: DictConfig) -> None:
    """What can be checked before MLflow or torch: bad values or data create nothing."""
    from .config import check_values
    from .tracking.store import bound_tracking, check_store, tracking_uri

    check_job(cfg)
    check_values(cfg)
    check_cache_dir()
    check_data_set(cfg.data)
    check_store(tracking_uri(cfg))
    bound_tracking(cfg)


def check_cache_dir(create: bool = True) -> None:
    """$TRIP_EXP_DATA (where the twin and pretrained nets are cached) must be a folder we can
    write, or make: said before anything is rendered or trained. A dry run (`create=False`)
    leaves nothing: a folder made and removed in the nearest existing one must work."""
    import tempfile

    if not (value := os.environ.get("TRIP_EXP_DATA")):
        return
    try:
        if not create:  # a folder made and removed where the cache would be made
            folder = next(p for p in [Path(value), *Path(value).parents] if p.exists())
            with tempfile.TemporaryDirectory(dir=folder):
                return
        Path(value).mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=value):
            pass
    except OSError as err:
        raise ConfigError(
            f"TRIP_EXP_DATA={value}: cannot write the twin and nets cache there "
            f"({err.strerror or err})"
        ) from None


def failed(out: Path, status: dict, message: str, code: int, multirun: bool) -> None:
    print(f"error: {message}", file=sys.stderr)
    out.write_text(json.dumps(status | {"status": "FAILED", "error": message}))
    if not multirun:
        sys.exit(code)


def print_dry_run(cfg: DictConfig) -> None:
    o = cfg.optimiser
    print(
        f"dry run: {cfg.model.name} fusion={cfg.fusion.name} modality={cfg.modality.name} "
        f"profile={cfg.profile.name} folds={cfg.folds.name} optimiser={o.name} lr={o.lr} "
        f"final_lr_mult={o.final_lr_mult} first_lr_mult={o.first_lr_mult} "
        f"shared_lr_mult={o.shared_lr_mult} shared_dropout={cfg.fusion.get('shared_dropout')}"
    )


def run_job(cfg: DictConfig, status: dict) -> int:
    """Run the approach; its outcome into `status`; the exit code a single job would have."""
    from .app.experiment import run
    from .tracking.store import tracking_failure, tracking_uri

    try:
        outcome = run(cfg, status["overrides"])
        status |= {"status": outcome.status, "run_id": outcome.run_id}
        show_result(cfg, outcome, tracking_uri(cfg))
        return 0
    except UserError as err:
        status |= {"status": "FAILED", "error": str(err)}
        print(f"error: {err}", file=sys.stderr)
        return USER_EXIT
    except Exception as err:
        if (failure := tracking_failure(err, tracking_uri(cfg))) is not None:
            status |= {"status": "FAILED", "error": str(failure)}
            print(f"error: {failure}", file=sys.stderr)
            return USER_EXIT
        # A bug: its traceback in the run's error.txt, or here when that failed.
        status |= {"status": "FAILED", "error": f"{type(err).__name__}: {err}"}
        if getattr(err, "error_txt", False):
            print(
                f"error: {type(err).__name__}: {err} (traceback in the run's error.txt)",
                file=sys.stderr,
            )
        else:
            traceback.print_exc()
        return 1


def dry_run(job: list[str]) -> bool:
    """Whether the first job is a dry run, once `check_job` passed it: `check_command_line`
    checks every swept value (each with the others' first), not a job without sweeps."""
    from hydra import compose, initialize_config_dir

    from .config import CONF_DIR

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=job)
    check_job(cfg)
    return bool(cfg.dry_run)


if __name__ == "__main__":
    try:
        check_choices(check_overrides(sys.argv[1:]))
        check_launcher(sys.argv[1:])
        jobs = check_command_line(sys.argv[1:], check=check_job)
        if jobs and dry_run(jobs[0]):  # before Hydra: no output folder, no store
            from .app.plan import show

            check_cache_dir(create=False)

            show(jobs)
            sys.exit(0)
        os.environ[SWEEP_JOBS] = str(len(jobs))
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(USER_EXIT)
    try:
        run_app(main)
    except Killed as err:  # in the sweep process: its workers are stopped, their runs KILLED
        print(f"stopped by {err}: the runs it had open ended KILLED; no receipt", file=sys.stderr)
        exit_killed(err)
