"""What the fold and approach runs log to MLflow and what a rerun reads back: a fold's max-F1
metrics, a table of its operating points, curves and their figures, test predictions and
per-frame counts (the artifacts' names are here), its frames as dataset inputs; an approach
run's fold-averaged values; a finished fold and a source net's predictions read back. It
computes nothing: the numbers come from `pipeline` (result code), so renaming an artifact or
rewording a tag reruns no training."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from trip_exp.data.folds import Fold
from trip_exp.pipeline.approach import ApproachResult
from trip_exp.pipeline.fold import FoldResult, fold_from_frames
from trip_exp.scoring.metrics import METRICS, in_percent
from trip_exp.training.loop import TrainResult

from .runs import temp_dir

PREDICTIONS, FRAME_STATS = "predictions.npz", "frame_stats.npz"


def operating_table(points: dict[str, dict[str, float]], trivial: dict[str, float]) -> dict:
    """The fold's operating points as one table (`operating_points.json`, percent): the max-F1
    point, the point at 0.5 and the everything-is-trip predictor, with their thresholds."""
    # The everything-is-trip predictor is the curves' threshold-0 point (every score is >= 0),
    # whatever threshold `trivial` was read at.
    everything = trivial | {"threshold": 0.0}
    rows = {"max F1": points["max_f1"], "at 0.5": points["at_0.5"], "everything trip": everything}
    rows = {name: in_percent(row) for name, row in rows.items()}
    keys = ["threshold", *METRICS]
    return {"point": list(rows)} | {
        k: [r.get(k, float("nan")) for r in rows.values()] for k in keys
    }


def point_metrics(points: dict[str, dict[str, float]]) -> dict[str, float]:
    """The max-F1 point's values and the point at 0.5 as `<m>_at_0.5` (its threshold is a
    tag: a setting, not a metric to chart)."""
    values = {m: v for m, v in points["max_f1"].items() if m != "threshold"}
    values |= {f"{m}_at_0.5": v for m, v in points["at_0.5"].items() if m != "threshold"}
    return values


def log_curves(tracker, run_id: str, curves, series: dict, title: str) -> None:
    """`curves.csv` and the `curves` table of `curves` (percent), and the two figures of every
    curve set in `series`."""
    from trip_exp.tracking import plots

    tracker.client.log_text(run_id, plots.curves_csv(in_percent(curves)), "curves.csv")
    tracker.log_table(run_id, in_percent(curves), "curves")
    for name, make in (
        ("pr_curve.png", plots.precision_recall),
        ("iou_vs_obj_det.png", plots.iou_vs_detection),
    ):
        fig = make(series, title=title)
        tracker.client.log_figure(run_id, fig, name)
        plots.close(fig)


def log_fold(tracker, run_id: str, result: FoldResult, samples: dict) -> None:
    """A fold's metrics (its losses are logged live: `Tracker.live_losses`), curves and
    predictions. Its metrics are the max-F1 point's (percent) and the validation loss, the runs
    table's columns; the other operating points are a table, not a chart each."""
    values = {m: v for m, v in result.points["max_f1"].items() if m != "threshold"}
    tracker.log_table(run_id, operating_table(result.points, result.trivial), "operating_points")
    tracker.client.set_tag(run_id, "threshold", f"{result.points['max_f1']['threshold']:.4f}")
    if result.training is not None:
        t = result.training
        values |= {"val_loss": t.best_val_loss, "train_seconds": t.seconds}
        tracker.client.set_tag(run_id, "best_iteration", str(t.best_iteration))
    tracker.log_metrics(run_id, in_percent(values))
    name = result.fold.name
    log_curves(tracker, run_id, result.curves, {name: result.curves}, f"test {name}")
    with temp_dir() as tmp:
        path = Path(tmp) / PREDICTIONS
        arrays = {
            f"{seq}/{samples[(seq, idx)].stem}": p.astype(np.float16)
            for (seq, idx), p in result.predictions.items()
        }
        np.savez_compressed(path, **arrays)
        tracker.log_file(run_id, path)
        # Per-frame sufficient statistics, in test-frame order (`frames` names them).
        stats = Path(tmp) / FRAME_STATS
        names = np.array([f"{seq}/{samples[(seq, idx)].stem}" for seq, idx in result.fold.test])
        np.savez_compressed(stats, frames=names, **result.frames)
        tracker.log_file(run_id, stats)


def fold_params(fold: Fold) -> dict[str, str | int]:
    return {
        "fold.name": fold.name,
        "fold.test": ",".join(sorted({seq for seq, _ in fold.test})),
        "fold.n_train": len(fold.train),
        "fold.n_val": len(fold.val),
        "fold.n_test": len(fold.test),
    }


def log_fold_inputs(tracker, run_id: str, cfg, fold: Fold, digest: str, root) -> None:
    """The fold's train, validation and test frames as MLflow dataset inputs."""
    import hashlib

    for role, keys in (("train", fold.train), ("val", fold.val), ("test", fold.test)):
        frames = sorted(f"{seq}/{idx}" for seq, idx in keys)
        part = hashlib.sha256((digest + "".join(frames)).encode()).hexdigest()
        floors = sorted({seq for seq, _ in keys})
        tracker.log_dataset(
            run_id,
            f"{cfg.data.name}-{fold.name}-{role}",
            part,
            root,
            role,
            {"frames": len(frames), "floors": floors, "data_digest": digest},
        )


def kept_fold(tracker, run, fold: Fold, trivial: dict[str, float]) -> FoldResult:
    """A fold that finished before its job was stopped (preempted, requeued, cancelled), read
    back from its run's saved per-frame counts (`pipeline.fold.fold_from_frames`)."""
    with temp_dir() as tmp:
        path = tracker.download(run.info.run_id, FRAME_STATS, Path(tmp))
        with np.load(path) as saved:
            frames = {k: saved[k] for k in saved.files if k != "frames"}
    m, tags = run.data.metrics, run.data.tags
    training = None
    if "val_loss" in m:
        training = TrainResult(int(tags.get("best_iteration", 0)), m["val_loss"])
    return fold_from_frames(fold, frames, training, trivial)


def load_predictions(tracker, run_id: str, samples: dict, fold: Fold) -> list[np.ndarray]:
    with temp_dir() as tmp:
        path = tracker.download(run_id, PREDICTIONS, Path(tmp))
        with np.load(path) as saved:
            out = []
            for key in fold.test:
                name = f"{key[0]}/{samples[key].stem}"
                if name not in saved:
                    raise RuntimeError(f"run {run_id} has no saved prediction for {name}")
                out.append(saved[name].astype(np.float32))
    return out


def weight_tags(weights: dict) -> dict[str, str]:
    """Which checkpoint each stream source started from, and its content digest."""
    from trip_exp.tracking.provenance import file_digest

    tags = {}
    for source, path in weights.items():
        if path and Path(path).is_file():  # a missing file is the model's error to name
            tags[f"weights.{source}"] = str(path)
            tags[f"weights_digest.{source}"] = file_digest(Path(path))
    return tags


@contextmanager
def fold_run(tracker, approach: str, tags: dict, parent: str, cfg, fold: Fold, digest, root):
    """A fold's run under its approach run, with the fold's params and frames logged."""
    with tracker.run(f"{approach}/{fold.name}", tags, parent=parent) as run_id:
        tracker.log_params(run_id, fold_params(fold))
        log_fold_inputs(tracker, run_id, cfg, fold, digest, root)
        yield run_id


def log_approach(tracker, run_id: str, result: ApproachResult, title: str) -> None:
    """The approach run's values: its fold-averaged points, validation loss, each fold's F1,
    the everything-is-trip predictor (percent), its threshold, curves and their figures."""
    values = point_metrics(result.points) | {"val_loss": result.val_loss}
    values |= {f"f1.{fold}": f1 for fold, f1 in result.fold_f1.items()}
    values |= {f"trivial_{m}": v for m, v in result.trivial.items()}
    tracker.log_metrics(run_id, in_percent(values))
    tracker.client.set_tag(run_id, "threshold", f"{result.points['max_f1']['threshold']:.4f}")
    series = {r.fold.name: r.curves for r in result.folds} | {"mean": result.curves}
    log_curves(tracker, run_id, result.curves, series, title)
