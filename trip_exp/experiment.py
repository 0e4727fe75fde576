"""One approach over its folds, tracked in MLflow: read the frames once, then per fold train on
the training floors, keep the lowest-validation-loss snapshot, predict the test floor, score
it and log it as a child of the approach run. Late overlay trains nothing: it combines the
saved test predictions of the two matching single-modality runs (running them if missing)."""

from __future__ import annotations

import time
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig

from .config import approach_name, check_approach
from .data import data_root, discover, iter_frames, make_folds
from .data.dataset import Sample, make_samples, stream_modalities
from .data.folds import Fold
from .data.layout import drop_frames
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
from .locking import named_lock
from .metrics import METRICS, Scores, frame_stats, object_pixels, operating_points, scores_of
from .models import build_model, start_weights
from .progress import eta
from .stacked import stacks_folds, train_stacked
from .train import TrainResult, predict, train


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)  # the only generator training draws from (init, dropout)


def load(cfg: DictConfig):
    """Check the approach, read every frame once, split the folds, make the samples."""
    check_approach(cfg.fusion.name, cfg.modality.name, cfg.model.name)
    root = data_root(cfg.data)
    sequences = discover(root, cfg.data.get("hha_root"))
    modalities = stream_modalities(cfg.fusion.name, cfg.modality.name)
    hha_dirs = [cfg.data.hha_folder] if "hha" in modalities else []
    frames = list(
        iter_frames(
            sequences,
            cfg.data.depth_unit_m,
            hha_dirs,
            on_bad_frame=cfg.data.on_bad_frame,
            depth8_unit_m=cfg.data.depth8_unit_m,
        )
    )
    sequences = drop_frames(sequences, {(f.files.sequence, f.files.index) for f in frames})
    folds = make_folds(sequences, cfg.folds.test, cfg.folds.val_fraction, int(cfg.seed))
    size = (int(cfg.data.input.height), int(cfg.data.input.width))
    samples = make_samples(frames, modalities, size, cfg.data.hha_folder, cfg.data.normalise)
    for s in samples.values():  # scored in every run: keep indices, not masks
        s.objects = object_pixels(s.objects)
    return root, folds, samples


def score(samples: list[Sample], predictions: list[np.ndarray]) -> Scores:
    return scores_of(per_frame(samples, predictions))


def per_frame(samples: list[Sample], predictions: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Each test frame's sufficient statistics (for the report's bootstrap intervals)."""
    frames = [
        Scores().add(prob, s.labels, s.objects)
        for s, prob in zip(samples, predictions, strict=True)
    ]
    return frame_stats(frames)


def trivial(samples: list[Sample]) -> dict[str, float]:
    """The everything-is-trip predictor on these frames: the floor every number is read
    against (precision = the trip-pixel fraction, recall and object detection 1)."""
    ones = [np.ones(s.shape, np.float32) for s in samples]
    return operating_points(score(samples, ones).curves())["at_0.5"]


def run_fold(
    cfg: DictConfig,
    fold: Fold,
    samples: dict,
    progress: bool = True,
    desc: str = "",
    on_validate=None,
) -> FoldResult:
    seed = int(cfg.seed)
    seed_everything(seed)
    model = build_model(cfg)
    train_set = [samples[k] for k in fold.train]
    val_set = [samples[k] for k in fold.val]
    result = train(
        model,
        train_set,
        val_set,
        cfg,
        seed,
        desc=desc or fold.name,
        progress=progress,
        on_validate=on_validate,
    )
    return tested(cfg, fold, model, result, samples)


def run_folds_stacked(
    cfg: DictConfig, folds: list[Fold], samples: dict, progress=True, desc="", on_validate=None
) -> list[FoldResult]:
    """`run_fold` for several folds at once (`train.stack`): each fold's net starts as
    `run_fold`'s would, and all train in one stacked computation (`stacked.train_stacked`)."""
    seed = int(cfg.seed)
    models = []
    for _ in folds:
        seed_everything(seed)  # every fold's net starts from the same draw, as one by one
        models.append(build_model(cfg))
    results = train_stacked(
        models,
        [[samples[k] for k in f.train] for f in folds],
        [[samples[k] for k in f.val] for f in folds],
        [cfg] * len(folds),
        [seed] * len(folds),
        desc=desc,
        progress=progress,
        on_validate=on_validate,
    )
    return [tested(cfg, f, m, r, samples) for f, m, r in zip(folds, models, results, strict=True)]


def tested(cfg, fold: Fold, model, result: TrainResult, samples: dict) -> FoldResult:
    """The trained net of a fold on its test floor: predictions, curves and points."""
    test_set = [samples[k] for k in fold.test]
    probs = predict(model, test_set, cfg)
    frames = per_frame(test_set, probs)
    curves = scores_of(frames).curves()
    return FoldResult(
        fold=fold,
        curves=curves,
        points=operating_points(curves),
        predictions={s.key: p for s, p in zip(test_set, probs, strict=True)},
        training=result,
        trivial=trivial(test_set),
        frames=frames,
    )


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


FUSION_TEXT = {
    "none": "No fusion: one FCN-32s (VGG16) on {stream}",
    "early": "Early fusion: colour and {stream} stacked at the input of one FCN-32s",
    "mid": "Mid fusion: a colour and a {stream} stream joined at {at}, then shared layers",
    "late_overlay": "Late overlay: the colour net's and the {stream} net's predictions, {stream} "
    "where depth was recorded",
    "late_prop": "Late proportional fusion (MixDCNN): a colour and a {stream} stream gated per "
    "pixel by their confidence",
}
STREAM_TEXT = {"rgb": "colour", "d": "raw depth", "hha": "HHA"}
PAIR_TEXT = {"rgb": "RGB", "d": "RGB-D", "hha": "RGB-HHA"}


def description(cfg: DictConfig, folds: list[Fold]) -> str:
    """The run's note in MLflow: what the approach is and which row of the paper it is."""
    table = "I" if cfg.folds.name == "by_floor" else "II"
    if cfg.model.name == "tripnet":
        what, row = "TripNet (McMahon et al. 2015): AlexNet on colour regions", "TripNet"
    else:
        stream = STREAM_TEXT[cfg.modality.name]
        what = FUSION_TEXT[cfg.fusion.name].format(stream=stream, at=cfg.fusion.get("at"))
        pairs = STREAM_TEXT if cfg.fusion.name == "none" else PAIR_TEXT
        row = f"{cfg.fusion.name}, {pairs[cfg.modality.name]}"
    return (
        f'{what}.\n\nReproduces Table {table}, row "{row}", of McMahon et al., RA-L 2017 '
        f"(profile `{cfg.profile.name}`, data `{cfg.data.name}`). {len(folds)} fold(s), "
        f"test floors: {', '.join(f.name for f in folds)}. Metrics are fold-averaged at the "
        "max-F1 threshold; `trivial_*` is the everything-is-trip predictor on the same frames."
    )


def single_modality(cfg: DictConfig, modality: str) -> DictConfig:
    """The fusion=none config a late overlay reads from: the same everything else."""
    from omegaconf import OmegaConf

    from .config import CONF_DIR

    single = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    for group, option in (("fusion", "none"), ("modality", modality)):
        node = OmegaConf.load(CONF_DIR / group / f"{option}.yaml")
        node.pop("defaults", None)  # its schema: Hydra's business, not a config value
        single[group] = node
    return single


def fold_hash(chash: str, fold: Fold) -> str:
    import hashlib

    return hashlib.sha256(f"{chash}/{fold.name}".encode()).hexdigest()[:16]


def overlay_fold(cfg, tracker, fold: Fold, samples: dict, sources: dict[str, str]) -> FoldResult:
    """Late overlay on one fold from the single-modality fold runs' saved predictions."""
    from .models import overlay

    test_set = [samples[k] for k in fold.test]
    colour = load_predictions(tracker, sources["rgb"], samples, fold)
    second = load_predictions(tracker, sources["second"], samples, fold)
    probs = [
        np.asarray(overlay(c, d, s.depth_valid, cfg.fusion.combine), np.float32)
        for c, d, s in zip(colour, second, test_set, strict=True)
    ]
    frames = per_frame(test_set, probs)
    curves = scores_of(frames).curves()
    return FoldResult(
        fold,
        curves,
        operating_points(curves),
        {s.key: p for s, p in zip(test_set, probs, strict=True)},
        trivial=trivial(test_set),
        frames=frames,
    )


def overlay_sources(cfg, tracker, overrides, progress, roots) -> tuple[dict[str, dict], float]:
    """Fold name -> fold run ids of the two single-modality approaches, and their mean
    validation loss; runs an approach first when it has no finished run on this data and
    code (`resume_key`)."""
    from .provenance import resume_key

    found, val_losses = {}, []
    for role, modality in (("rgb", "rgb"), ("second", cfg.modality.name)):
        single = single_modality(cfg, modality)
        key = resume_key(single, roots)
        # Parallel overlay jobs need the same colour run: one trains it, the others wait.
        with named_lock(f"single-{key}"):
            parent = tracker.finished_run(key)
            if parent is None:
                print(f"late overlay: running fusion=none modality={modality} first")
                extra = [*overrides, "fusion=none", f"modality={modality}"]
                outcome = run(single, extra, progress)
                if outcome.status not in ("FINISHED", "SKIPPED"):
                    raise RuntimeError(f"fusion=none modality={modality} ended {outcome.status}")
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
    from .metrics import average
    from .provenance import config_hash, git_state, input_roots, provenance_tags, resume_key
    from .store import experiment_name, tracking_uri
    from .tracking import Tracker

    check_approach(cfg.fusion.name, cfg.modality.name, cfg.model.name)
    chash = config_hash(cfg)
    name = approach_name(cfg)
    weights = {} if cfg.fusion.name == "late_overlay" else start_weights(cfg)
    root, folds, samples = load(cfg)  # bad data stops here, before the store is touched
    tracker = Tracker(tracking_uri(cfg), experiment_name(cfg))
    roots = input_roots(cfg, root)
    key = resume_key(cfg, roots)  # config, data, code and weights: any change is a new run
    previous = None
    if cfg.resume:
        done = tracker.finished_run(key)
        if done is not None:
            print(f"{name}: already finished as run {done.info.run_id} (resume=false reruns it)")
            return ApproachOutcome("SKIPPED", done.info.run_id)
        # A stopped job of the same approach, data and code (preempted, requeued, cancelled):
        # continue its run and keep the folds it finished.
        previous = tracker.unfinished_run(key)
    show_plan(cfg, root, folds)
    tags = provenance_tags(cfg, roots, git := git_state(), chash, key) | {"level": "approach"}
    tags |= weight_tags(weights)
    tags["mlflow.note.content"] = description(cfg, folds)
    outcome = ApproachOutcome("RUNNING", experiment_id=tracker.experiment_id)
    system = bool(cfg.tracking.get("system_metrics"))
    reopen = previous.info.run_id if previous is not None else None
    with tracker.run(name, tags, system_metrics=system, reopen=reopen) as run_id:
        outcome.run_id = run_id
        if reopen:
            print(f"{name}: continuing run {run_id}, which ended {previous.info.status}")
        tracker.log_provenance(run_id, cfg, overrides, {"git": git})
        digest = tags["data_digest"]
        tracker.log_dataset(
            run_id,
            cfg.data.name,
            digest,
            root,
            "cross-validation",
            {"frames": len(samples), "floors": [s.name for s in discover(root, None)]},
        )
        sources, overlay_val = {}, None
        if cfg.fusion.name == "late_overlay":
            sources, overlay_val = overlay_sources(cfg, tracker, overrides, progress, roots)
        done: dict[str, FoldResult] = {}
        todo, started = [], time.monotonic()
        for k, fold in enumerate(folds, 1):
            fold_tags = tags | {
                "level": "fold",
                "fold": fold.name,
                "config_hash": fold_hash(chash, fold),
                "resume_key": fold_hash(key, fold),
                "mlflow.note.content": f"Fold {k} of {len(folds)} of {name}: test floor "
                f"{fold.name}, trained on the other floors.",
            }
            desc = f"{name} fold {k}/{len(folds)} {fold.name}"
            kept = tracker.finished_run(fold_tags["resume_key"], run_id) if reopen else None
            if kept is not None:
                done[fold.name] = kept_fold(tracker, kept, fold)
                print(f"{desc}: kept, finished before as run {kept.info.run_id}", flush=True)
            else:
                todo.append((fold, fold_tags, desc))

        def finished(result: FoldResult, desc: str, stacked: bool = False) -> None:
            done[result.fold.name] = result
            f1 = result.points["max_f1"]["f1"]
            left = eta(time.monotonic() - started, len(done), len(folds))
            when = "trained stacked with the others" if stacked else f"job ETA {left}"
            print(f"{desc}: max F1 {100 * f1:.1f}% ({when})", flush=True)

        if len(todo) > 1 and cfg.fusion.name != "late_overlay" and stacks_folds(cfg):
            # The folds' runs open together and train as one stacked net.
            together = {"stacked_folds": str(len(todo))}  # trained in one computation
            with ExitStack() as runs:
                ids = []
                for fold, fold_tags, _ in todo:
                    opened = fold_run(
                        tracker, name, fold_tags | together, run_id, cfg, fold, digest, root
                    )
                    ids.append(runs.enter_context(opened))
                live = [tracker.live_losses(i) for i in ids]
                stacked = run_folds_stacked(
                    cfg, [f for f, _, _ in todo], samples, progress, f"{name} folds", live
                )
                for fold_run_id, result, (_, _, desc) in zip(ids, stacked, todo, strict=True):
                    log_fold(tracker, fold_run_id, result, samples)
                    finished(result, desc, stacked=True)
            todo = []
        for fold, fold_tags, desc in todo:
            with fold_run(tracker, name, fold_tags, run_id, cfg, fold, digest, root) as fold_run_id:
                if cfg.fusion.name == "late_overlay":
                    if set(sources.get(fold.name, {})) != {"rgb", "second"}:
                        raise RuntimeError(f"no finished single-modality fold run for {fold.name}")
                    result = overlay_fold(cfg, tracker, fold, samples, sources[fold.name])
                else:
                    live = tracker.live_losses(fold_run_id)
                    result = run_fold(
                        cfg, fold, samples, progress=progress, desc=desc, on_validate=live
                    )
                log_fold(tracker, fold_run_id, result, samples)
            finished(result, desc)
        results = [done[f.name] for f in folds]
        mean = average([r.curves for r in results])
        outcome.points = operating_points(mean)
        values = point_metrics(outcome.points)
        if overlay_val is not None:
            values["val_loss"] = overlay_val
        else:
            values["val_loss"] = float(np.mean([r.training.best_val_loss for r in results]))
        values |= {f"f1.{r.fold.name}": r.points["max_f1"]["f1"] for r in results}
        outcome.trivial = {m: float(np.mean([r.trivial[m] for r in results])) for m in METRICS}
        values |= {f"trivial_{m}": v for m, v in outcome.trivial.items()}  # the fold average
        tracker.log_metrics(run_id, values)
        tracker.client.set_tag(run_id, "threshold", f"{outcome.points['max_f1']['threshold']:.4f}")
        series = {r.fold.name: r.curves for r in results} | {"mean": mean}
        log_curves(tracker, run_id, mean, series, name)
        outcome.folds = [(r.fold.name, r.points["max_f1"]) for r in results]
    outcome.status = "FINISHED"
    return outcome
