"""One approach over its folds, tracked in MLflow: read the frames once, then per fold train on
the training floors, keep the lowest-validation-loss snapshot, predict the test floor, score
it and log it as a child of the approach run. An approach that combines other approaches'
nets (late overlay) trains nothing: it combines the saved test predictions of the runs it
reads (`Approach.sources`), running them first when missing."""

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
from trip_exp.progress import eta
from trip_exp.scoring.metrics import METRICS, UNIT_TAG, in_percent, operating_points
from trip_exp.training.stacked import stacks_folds

from .fold import fold_result, load, run_fold, run_folds_stacked, start_weights, trivial
from .fold_runs import (
    FoldResult,
    fold_run,
    kept_fold,
    load_predictions,
    log_curves,
    log_fold,
    point_metrics,
    weight_tags,
)

# --- approaches that combine other approaches' nets -------------------------------------------


def source_config(cfg: DictConfig, fusion: str, modality: str) -> DictConfig:
    """The config of a run a combining approach reads: the same everything else."""
    from omegaconf import OmegaConf

    from trip_exp.config import CONF_DIR

    source = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    for group, option in (("fusion", fusion), ("modality", modality)):
        node = OmegaConf.load(CONF_DIR / group / f"{option}.yaml")
        node.pop("defaults", None)  # its schema: Hydra's business, not a config value
        source[group] = node
    return source


def combined_fold(cfg, approach: Approach, tracker, fold: Fold, samples, runs) -> FoldResult:
    """A combining approach on one fold, from its sources' fold runs' saved predictions."""
    test_set = [samples[k] for k in fold.test]
    predictions = {role: load_predictions(tracker, i, samples, fold) for role, i in runs.items()}
    return fold_result(fold, test_set, approach.combine(cfg, predictions, test_set))


def source_runs(cfg, approach: Approach, tracker, overrides, progress, roots):
    """Fold name -> {role: fold run id} of the runs a combining approach reads, and their
    mean validation loss; runs a source first when it has no finished run on this data and
    code (`resume_key`)."""
    from trip_exp.tracking.provenance import resume_key

    found, val_losses = {}, []
    for role, (fusion, modality) in approach.sources(cfg.modality.name).items():
        source = source_config(cfg, fusion, modality)
        source.resume = True  # a finished source is read, never trained again (resume=false too)
        key = resume_key(source, roots)
        parent = tracker.finished_run(key)
        if parent is None:  # `run` takes the source's lock: a sweep's own job may be on it
            print(f"{run_name(cfg)}: running fusion={fusion} modality={modality} first")
            extra = [*overrides, f"fusion={fusion}", f"modality={modality}"]
            outcome = run(source, extra, progress)
            if outcome.status not in ("FINISHED", "SKIPPED"):
                raise RuntimeError(f"fusion={fusion} modality={modality} ended {outcome.status}")
            parent = tracker.finished_run(key)
        val_losses.append(parent.data.metrics.get("val_loss", np.nan))
        for child in tracker.children(parent.info.run_id):
            if child.info.status == "FINISHED":
                found.setdefault(child.data.tags["fold"], {})[role] = child.info.run_id
    return found, float(np.mean(val_losses))


# --- the tracked approach run -------------------------------------------------------------


@dataclass
class ApproachOutcome:
    status: str  # FINISHED, SKIPPED (already finished), FAILED, KILLED
    run_id: str | None = None
    experiment_id: str | None = None
    points: dict | None = None
    folds: list[tuple[str, dict]] = field(default_factory=list)
    trivial: dict[str, float] = field(default_factory=dict)  # fold-averaged, like the points
    error: str = ""


STREAM_TEXT = {"rgb": "colour", "d": "raw depth", "hha": "HHA"}


def description(cfg: DictConfig, folds: list[Fold]) -> str:
    """The run's note in MLflow: what the approach is and which row of the paper it is."""
    approach = of(cfg)
    what = approach.text.format(stream=STREAM_TEXT[cfg.modality.name], cfg=cfg)
    row = " ".join(approach.row_label(cfg.modality.name))
    return (
        f'{what}.\n\nReproduces Table {cfg.folds.table}, row "{row}", of McMahon et al., RA-L 2017 '
        f"(profile `{cfg.profile.name}`, data `{cfg.data.name}`). {len(folds)} fold(s), "
        f"test floors: {', '.join(f.name for f in folds)}. Metrics are fold-averaged at the "
        "max-F1 threshold, in percent; `trivial_*` is the everything-is-trip predictor on the same "
        "frames."
    )


def fold_hash(chash: str, fold: Fold) -> str:
    import hashlib

    return hashlib.sha256(f"{chash}/{fold.name}".encode()).hexdigest()[:16]


def show_plan(cfg: DictConfig, root, folds) -> None:
    print(
        f"approach fusion={cfg.fusion.name} modality={cfg.modality.name} model={cfg.model.name}"
        f"  profile={cfg.profile.name}  folds={cfg.folds.name}  seed={cfg.seed}"
    )
    print(f"data {cfg.data.name}: {root}")
    print(f"{'test floor':<22} {'test':>5} {'train':>6} {'val':>4}")
    for fold in folds:
        print(f"{fold.name:<22} {len(fold.test):>5} {len(fold.train):>6} {len(fold.val):>4}")


@dataclass
class Job:
    """One approach's tracked run: what every step of it reads."""

    cfg: DictConfig
    approach: Approach
    name: str
    tracker: object
    folds: list[Fold]
    samples: dict
    root: object
    roots: list
    overrides: tuple
    progress: bool
    weights: dict  # the streams' checkpoint files (`fold.start_weights`)
    done: dict = field(default_factory=dict)  # fold name -> FoldResult
    started: float = field(default_factory=time.monotonic)

    def finished(self, result: FoldResult, desc: str, stacked: bool = False) -> None:
        self.done[result.fold.name] = result
        f1 = result.points["max_f1"]["f1"]
        left = eta(time.monotonic() - self.started, len(self.done), len(self.folds))
        if not self.approach.trains:
            when = "combined from its sources' saved predictions"
        else:
            when = "trained stacked with the others" if stacked else f"job ETA {left}"
        print(f"{desc}: max F1 {100 * f1:.1f}% ({when})", flush=True)


def run(cfg: DictConfig, overrides=(), progress: bool = True) -> ApproachOutcome:
    """One approach over its folds, logged as an approach run with one child per fold."""
    from trip_exp.tracking.provenance import input_roots, resume_key
    from trip_exp.tracking.runs import Tracker
    from trip_exp.tracking.store import experiment_name, tracking_uri

    check_config(cfg)
    approach, name = of(cfg), run_name(cfg)
    weights = start_weights(cfg) if approach.trains else {}
    root, folds, samples = load(cfg)  # bad data stops here, before the store is touched
    tracker = Tracker(tracking_uri(cfg), experiment_name(cfg))
    roots = input_roots(cfg, root)
    key = resume_key(cfg, roots)  # config, data, code and weights: any change is a new run
    job = Job(cfg, approach, name, tracker, folds, samples, root, roots, tuple(overrides),
              progress, weights)  # fmt: skip
    # Two jobs of one sweep may need the same run (a `none` net and late overlay, which reads
    # it): one trains it while the other waits, then finds it finished. The lock is a file
    # lock on this machine: jobs of one sweep on several nodes can still both train it.
    with named_lock(f"run-{key}"):
        return resumed_or_tracked(job, key)


def resumed_or_tracked(job: Job, key: str) -> ApproachOutcome:
    previous = None
    if job.cfg.resume:
        done = job.tracker.finished_run(key)
        if done is not None:
            run_id = done.info.run_id
            print(f"{job.name}: already finished as run {run_id} (resume=false reruns it)")
            return ApproachOutcome("SKIPPED", done.info.run_id)
        # A stopped job of the same approach, data and code (preempted, requeued, cancelled):
        # continue its run and keep the folds it finished.
        previous = job.tracker.unfinished_run(key)
    show_plan(job.cfg, job.root, job.folds)
    return tracked(job, key, previous)


def tracked(job: Job, key: str, previous) -> ApproachOutcome:
    from trip_exp.tracking.provenance import config_hash, git_state, provenance_tags

    cfg, tracker = job.cfg, job.tracker
    chash = config_hash(cfg)
    tags = provenance_tags(cfg, job.roots, git := git_state(), chash, key) | {"level": "approach"}
    tags[UNIT_TAG] = "percent"  # its fold runs' too: they start from these tags
    tags |= weight_tags(job.weights)
    tags["mlflow.note.content"] = description(cfg, job.folds)
    outcome = ApproachOutcome("RUNNING", experiment_id=tracker.experiment_id)
    system = bool(cfg.tracking.get("system_metrics"))
    reopen = previous.info.run_id if previous is not None else None
    with tracker.run(job.name, tags, system_metrics=system, reopen=reopen) as run_id:
        outcome.run_id = run_id
        if reopen:
            print(f"{job.name}: continuing run {run_id}, which ended {previous.info.status}")
        tracker.log_provenance(run_id, cfg, job.overrides, {"git": git})
        floors = [s.name for s in discover(job.root, None)]
        info = {"frames": len(job.samples), "floors": floors}
        digest = tags["data_digest"]
        tracker.log_dataset(run_id, cfg.data.name, digest, job.root, "cross-validation", info)
        sources, source_val = {}, None
        if not job.approach.trains:
            sources, source_val = source_runs(
                cfg, job.approach, tracker, job.overrides, job.progress, job.roots
            )
        todo = open_folds(job, tags, chash, key, run_id, reopen)
        if len(todo) > 1 and job.approach.trains and stacks_folds(cfg):
            train_folds_stacked(job, todo, run_id, digest)
            todo = []
        for fold, fold_tags, desc in todo:
            run_one_fold(job, fold, fold_tags, desc, run_id, digest, sources)
        summarise(job, run_id, outcome, source_val)
    outcome.status = "FINISHED"
    return outcome


def open_folds(job: Job, tags: dict, chash: str, key: str, run_id: str, reopen) -> list:
    """Each fold's tags, and the folds still to run (a continued run keeps its finished ones)."""
    todo = []
    for k, fold in enumerate(job.folds, 1):
        fold_tags = tags | {
            "level": "fold",
            "fold": fold.name,
            "config_hash": fold_hash(chash, fold),
            "resume_key": fold_hash(key, fold),
            "mlflow.note.content": f"Fold {k} of {len(job.folds)} of {job.name}: test floor "
            f"{fold.name}, trained on the other floors.",
        }
        desc = f"{job.name} fold {k}/{len(job.folds)} {fold.name}"
        kept = job.tracker.finished_run(fold_tags["resume_key"], run_id) if reopen else None
        if kept is not None:
            test_set = [job.samples[k] for k in fold.test]
            job.done[fold.name] = kept_fold(job.tracker, kept, fold, trivial(test_set))
            print(f"{desc}: kept, finished before as run {kept.info.run_id}", flush=True)
        else:
            todo.append((fold, fold_tags, desc))
    return todo


def train_folds_stacked(job: Job, todo: list, run_id: str, digest: str) -> None:
    """The folds' runs open together and train as one stacked net (`train.stack`)."""
    together = {"stacked_folds": str(len(todo))}  # trained in one computation
    with ExitStack() as runs:
        ids = []
        for fold, fold_tags, _ in todo:
            opened = fold_run(
                job.tracker, job.name, fold_tags | together, run_id, job.cfg, fold, digest, job.root
            )
            ids.append(runs.enter_context(opened))
        live = [job.tracker.live_losses(i) for i in ids]
        folds = [f for f, _, _ in todo]
        stacked = run_folds_stacked(
            job.cfg, folds, job.samples, job.progress, f"{job.name} folds", live, job.weights
        )
        for fold_run_id, result, (_, _, desc) in zip(ids, stacked, todo, strict=True):
            log_fold(job.tracker, fold_run_id, result, job.samples)
            job.finished(result, desc, stacked=True)


def run_one_fold(job: Job, fold, fold_tags, desc, run_id, digest, sources) -> None:
    cfg, tracker = job.cfg, job.tracker
    with fold_run(tracker, job.name, fold_tags, run_id, cfg, fold, digest, job.root) as fold_id:
        if not job.approach.trains:
            wanted = set(job.approach.sources(cfg.modality.name))
            if set(sources.get(fold.name, {})) != wanted:
                raise RuntimeError(f"no finished fold run of every source for {fold.name}")
            result = combined_fold(
                cfg, job.approach, tracker, fold, job.samples, sources[fold.name]
            )
        else:
            live = tracker.live_losses(fold_id)
            result = run_fold(cfg, fold, job.samples, job.progress, desc, live, job.weights)
        log_fold(tracker, fold_id, result, job.samples)
    job.finished(result, desc)


def summarise(job: Job, run_id: str, outcome: ApproachOutcome, source_val) -> None:
    """The fold-averaged metrics, curves and trivial predictor on the approach run."""
    from trip_exp.scoring.metrics import average

    tracker = job.tracker
    results = [job.done[f.name] for f in job.folds]
    mean = average([r.curves for r in results])
    outcome.points = operating_points(mean)
    values = point_metrics(outcome.points)
    if source_val is not None:  # its own validation loss: its sources'
        values["val_loss"] = source_val
    else:
        values["val_loss"] = float(np.mean([r.training.best_val_loss for r in results]))
    values |= {f"f1.{r.fold.name}": r.points["max_f1"]["f1"] for r in results}
    outcome.trivial = {m: float(np.mean([r.trivial[m] for r in results])) for m in METRICS}
    values |= {f"trivial_{m}": v for m, v in outcome.trivial.items()}  # the fold average
    tracker.log_metrics(run_id, in_percent(values))
    tracker.client.set_tag(run_id, "threshold", f"{outcome.points['max_f1']['threshold']:.4f}")
    series = {r.fold.name: r.curves for r in results} | {"mean": mean}
    log_curves(tracker, run_id, mean, series, job.name)
    outcome.folds = [(r.fold.name, r.points["max_f1"]) for r in results]
