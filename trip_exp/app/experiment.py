"""One approach over its folds as a tracked MLflow run: an approach run with one child per
fold. The numbers come from `pipeline` (result code: train on the training floors, keep the
lowest-validation-loss snapshot, predict and score the test floor); this module only orders
the steps, logs through `tracking` and prints what happens. An approach that trains and one
that combines other approaches' nets (late overlay) are two strategies (`Training`,
`Combining`), chosen once from the registry entry."""

from __future__ import annotations

import time
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np
from omegaconf import DictConfig

from trip_exp.approaches import Approach, check_config, of, run_name
from trip_exp.data import discover
from trip_exp.data.folds import Fold
from trip_exp.locking import named_lock
from trip_exp.pipeline.approach import source_config, summarise
from trip_exp.pipeline.fold import (
    FoldResult,
    combined_fold,
    load,
    run_fold,
    run_folds_stacked,
    start_weights,
    trivial,
)
from trip_exp.progress import eta
from trip_exp.scoring.metrics import UNIT_TAG
from trip_exp.training.stacked import stacks_folds


@dataclass
class ApproachOutcome:
    status: str  # FINISHED, SKIPPED (already finished), FAILED, KILLED
    run_id: str | None = None
    experiment_id: str | None = None
    points: dict | None = None
    folds: list[tuple[str, dict]] = field(default_factory=list)
    trivial: dict[str, float] = field(default_factory=dict)  # fold-averaged, like the points
    error: str = ""


@dataclass
class Job:
    """One approach's tracked run: its config, data, store and what it has done so far."""

    cfg: DictConfig
    name: str
    tracker: object  # tracking.runs.Tracker
    folds: list[Fold]
    samples: dict
    root: object  # the data set's folder (pathlib.Path)
    digest: str = ""  # the data's content digest (its provenance tag)
    done: dict = field(default_factory=dict)  # fold name -> FoldResult
    started: float = field(default_factory=time.monotonic)

    def finished(self, result: FoldResult, desc: str, how: str) -> None:
        self.done[result.fold.name] = result
        f1 = result.points["max_f1"]["f1"]
        if how == "eta":
            left = eta(time.monotonic() - self.started, len(self.done), len(self.folds))
            how = f"job ETA {left}"
        print(f"{desc}: max F1 {100 * f1:.1f}% ({how})", flush=True)


class Training:
    """An approach that trains a net per fold (one by one, or stacked: `train.stack`)."""

    def __init__(self, cfg: DictConfig):
        self.weights = start_weights(cfg)  # twin-pretrained nets are made here on first use

    def prepare(self, job: Job, overrides, progress) -> None:
        self.progress = progress

    def val_loss(self) -> float | None:
        return None  # the folds' own

    def run(self, job: Job, todo: list, run_id: str) -> None:
        from trip_exp.tracking.fold_runs import fold_run, log_fold

        if len(todo) > 1 and stacks_folds(job.cfg):
            return self.stacked(job, todo, run_id)
        for fold, tags, desc in todo:
            with fold_run(
                job.tracker, job.name, tags, run_id, job.cfg, fold, job.digest, job.root
            ) as i:
                live = job.tracker.live_losses(i)
                result = run_fold(
                    job.cfg, fold, job.samples, self.progress, desc, live, self.weights
                )
                log_fold(job.tracker, i, result, job.samples)
            job.finished(result, desc, "eta")
        return None

    def stacked(self, job: Job, todo: list, run_id: str) -> None:
        """The folds' runs open together and train as one stacked net."""
        from trip_exp.tracking.fold_runs import fold_run, log_fold

        together = {"stacked_folds": str(len(todo))}  # trained in one computation
        with ExitStack() as runs:
            ids = [
                runs.enter_context(
                    fold_run(
                        job.tracker,
                        job.name,
                        tags | together,
                        run_id,
                        job.cfg,
                        f,
                        job.digest,
                        job.root,
                    )
                )
                for f, tags, _ in todo
            ]
            live = [job.tracker.live_losses(i) for i in ids]
            folds = [f for f, _, _ in todo]
            desc = f"{job.name} folds"
            results = run_folds_stacked(
                job.cfg, folds, job.samples, self.progress, desc, live, self.weights
            )
            for i, result, (_, _, desc) in zip(ids, results, todo, strict=True):
                log_fold(job.tracker, i, result, job.samples)
                job.finished(result, desc, "trained stacked with the others")


class Combining:
    """An approach that combines the saved test predictions of other approaches' runs
    (`Approach.sources`), running a source first when it has no finished run."""

    def __init__(self, cfg: DictConfig):
        self.weights = {}  # it starts no net of its own

    def prepare(self, job: Job, overrides, progress) -> None:
        self.runs, self.source_val = source_runs(job, overrides, progress)

    def val_loss(self) -> float | None:
        return self.source_val  # it trains nothing: its sources' validation loss

    def run(self, job: Job, todo: list, run_id: str) -> None:
        from trip_exp.tracking.fold_runs import fold_run, load_predictions, log_fold

        wanted = set(of(job.cfg).sources(job.cfg.modality.name))
        for fold, tags, desc in todo:
            if set(self.runs.get(fold.name, {})) != wanted:
                raise RuntimeError(f"no finished fold run of every source for {fold.name}")
            with fold_run(
                job.tracker, job.name, tags, run_id, job.cfg, fold, job.digest, job.root
            ) as i:
                predictions = {
                    role: load_predictions(job.tracker, source, job.samples, fold)
                    for role, source in self.runs[fold.name].items()
                }
                result = combined_fold(job.cfg, fold, job.samples, predictions)
                log_fold(job.tracker, i, result, job.samples)
            job.finished(result, desc, "combined from its sources' saved predictions")


def strategy(approach: Approach):
    return Training if approach.trains else Combining


def source_runs(job: Job, overrides, progress) -> tuple[dict, float]:
    """Fold name -> {role: fold run id} of the runs a combining approach reads, and their
    mean validation loss; runs a source first when it has no finished run on this data and
    code (`resume_key`)."""
    from trip_exp.tracking.provenance import input_roots, resume_key

    cfg, tracker = job.cfg, job.tracker
    found, val_losses = {}, []
    for role, (fusion, modality) in of(cfg).sources(cfg.modality.name).items():
        source = source_config(cfg, fusion, modality)
        key = resume_key(source, input_roots(source, job.root))
        parent = tracker.finished_run(key)
        if parent is None:  # `run` takes the source's lock: a sweep's own job may be on it
            print(f"{job.name}: running fusion={fusion} modality={modality} first")
            outcome = run(
                source, [*overrides, f"fusion={fusion}", f"modality={modality}"], progress
            )
            if outcome.status not in ("FINISHED", "SKIPPED"):
                raise RuntimeError(f"fusion={fusion} modality={modality} ended {outcome.status}")
            parent = tracker.finished_run(key)
        val_losses.append(parent.data.metrics.get("val_loss", np.nan))
        for child in tracker.children(parent.info.run_id):
            if child.info.status == "FINISHED":
                found.setdefault(child.data.tags["fold"], {})[role] = child.info.run_id
    return found, float(np.mean(val_losses))


def show_plan(cfg: DictConfig, root, folds) -> None:
    print(
        f"approach fusion={cfg.fusion.name} modality={cfg.modality.name} model={cfg.model.name}"
        f"  profile={cfg.profile.name}  folds={cfg.folds.name}  seed={cfg.seed}"
    )
    print(f"data {cfg.data.name}: {root}")
    print(f"{'test floor':<22} {'test':>5} {'train':>6} {'val':>4}")
    for fold in folds:
        print(f"{fold.name:<22} {len(fold.test):>5} {len(fold.train):>6} {len(fold.val):>4}")


def run(cfg: DictConfig, overrides=(), progress: bool = True) -> ApproachOutcome:
    """One approach over its folds, logged as an approach run with one child per fold."""
    from trip_exp.tracking.provenance import input_roots, resume_key
    from trip_exp.tracking.runs import Tracker, finished_line
    from trip_exp.tracking.store import experiment_name, tracking_uri

    check_config(cfg)
    # The store first: a server that refuses the credentials says so before any rendering.
    tracker = Tracker(tracking_uri(cfg), experiment_name(cfg))
    work = strategy(of(cfg))(cfg)
    root, folds, samples = load(cfg)
    roots = input_roots(cfg, root)
    key = resume_key(cfg, roots)  # config, data, code, weights, runtime: any change is a new run
    job = Job(cfg, run_name(cfg), tracker, folds, samples, root)
    # Two jobs of one sweep may need the same run (a `none` net and late overlay, which reads
    # it): one trains it while the other waits, then finds it finished. The lock is a file
    # lock on this machine: jobs of one sweep on several nodes can still both train it.
    with named_lock(f"run-{key}"):
        previous = None
        if cfg.resume:
            if (done := tracker.finished_run(key)) is not None:
                print(finished_line(job.name, done.info.run_id))
                return ApproachOutcome("SKIPPED", done.info.run_id)
            # A stopped job of the same approach, data and code (preempted, requeued,
            # cancelled): continue its run and keep the folds it finished.
            previous = tracker.unfinished_run(key)
        show_plan(cfg, root, folds)
        return tracked(job, work, key, previous, overrides, progress)


def tracked(job: Job, work, key: str, previous, overrides, progress) -> ApproachOutcome:
    from trip_exp.tracking.fold_runs import log_approach, weight_tags
    from trip_exp.tracking.notes import approach_note
    from trip_exp.tracking.provenance import config_hash, git_state, input_roots, provenance_tags

    cfg, tracker = job.cfg, job.tracker
    chash = config_hash(cfg)
    roots = input_roots(cfg, job.root)
    tags = provenance_tags(cfg, roots, git := git_state(), chash, key) | {"level": "approach"}
    tags[UNIT_TAG] = "percent"  # its fold runs' too: they start from these tags
    tags |= weight_tags(work.weights)
    tags["mlflow.note.content"] = approach_note(cfg, job.folds)
    job.digest = tags["data_digest"]
    outcome = ApproachOutcome("RUNNING", experiment_id=tracker.experiment_id)
    system = bool(cfg.tracking.get("system_metrics"))
    reopen = previous.info.run_id if previous is not None else None
    with tracker.run(job.name, tags, system_metrics=system, reopen=reopen) as run_id:
        outcome.run_id = run_id
        if reopen:
            print(f"{job.name}: continuing run {run_id}, which ended {previous.info.status}")
        tracker.log_provenance(run_id, cfg, tuple(overrides), {"git": git})
        floors = [s.name for s in discover(job.root, None)]
        info = {"frames": len(job.samples), "floors": floors}
        tracker.log_dataset(run_id, cfg.data.name, job.digest, job.root, "cross-validation", info)
        work.prepare(job, overrides, progress)
        work.run(job, open_folds(job, tags, chash, key, run_id, reopen), run_id)
        result = summarise([job.done[f.name] for f in job.folds], work.val_loss())
        log_approach(tracker, run_id, result, job.name)
    outcome.status, outcome.points, outcome.trivial = "FINISHED", result.points, result.trivial
    outcome.folds = [(r.fold.name, r.points["max_f1"]) for r in result.folds]
    return outcome


def open_folds(job: Job, tags: dict, chash: str, key: str, run_id: str, reopen) -> list:
    """Each fold's tags, and the folds still to run (a continued run keeps its finished ones)."""
    from trip_exp.tracking.fold_runs import kept_fold
    from trip_exp.tracking.notes import fold_note
    from trip_exp.tracking.provenance import fold_hash

    todo, n = [], len(job.folds)
    for k, fold in enumerate(job.folds, 1):
        fold_tags = tags | {
            "level": "fold",
            "fold": fold.name,
            "config_hash": fold_hash(chash, fold.name),
            "resume_key": fold_hash(key, fold.name),
            "mlflow.note.content": fold_note(k, n, job.name, fold),
        }
        # parallel jobs of one approach differ by seed: the bars and lines name it
        seed = f" seed {tags['seed']}" if "seed" in tags else ""
        desc = f"{job.name}{seed} fold {k}/{n} {fold.name}"
        kept = job.tracker.finished_run(fold_tags["resume_key"], run_id) if reopen else None
        if kept is not None:
            test_set = [job.samples[i] for i in fold.test]
            job.done[fold.name] = kept_fold(job.tracker, kept, fold, trivial(test_set))
            print(f"{desc}: kept, finished before as run {kept.info.run_id}", flush=True)
        else:
            todo.append((fold, fold_tags, desc))
    return todo
