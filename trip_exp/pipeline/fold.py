"""One fold of an approach: the frames read once and split, a net trained on the training
floors with its lowest-validation-loss snapshot kept, its test-floor predictions scored."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig

from trip_exp.approaches import build_model, checkpoint_files, of, start_nets
from trip_exp.data import data_root, discover, iter_frames, make_folds
from trip_exp.data.dataset import Sample, make_samples, stream_modalities
from trip_exp.data.folds import Fold
from trip_exp.data.layout import drop_frames
from trip_exp.scoring.metrics import Scores, frame_stats, object_pixels, operating_points, scores_of
from trip_exp.training.loop import TrainResult, predict, train
from trip_exp.training.stacked import train_stacked


@dataclass
class FoldResult:
    """What one fold computes: its curves and operating points, test predictions, per-frame
    sufficient statistics, how training went, and the everything-is-trip predictor."""

    fold: Fold
    curves: dict[str, np.ndarray]
    points: dict[str, dict[str, float]]
    predictions: dict[tuple[str, str], np.ndarray]  # test frame key -> trip probabilities
    training: TrainResult | None = None
    trivial: dict[str, float] = field(default_factory=dict)  # everything-is-trip on the test set
    frames: dict[str, np.ndarray] = field(default_factory=dict)  # per-frame sufficient stats


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)  # the only generator training draws from (init, dropout)


def load(cfg: DictConfig):
    """Read every frame once, split the folds, make the samples (of a checked config:
    `approaches.check_config`)."""
    root = data_root(cfg.data)
    sequences = discover(root, cfg.data.get("hha_root"))
    modalities = stream_modalities(of(cfg).streams, cfg.modality.name)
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


def start_weights(cfg: DictConfig) -> dict:
    """The checkpoint files the approach's streams start from (`model.init`), the
    twin-pretrained nets made here on first use."""
    files = checkpoint_files(cfg)
    if files is None:
        from trip_exp.pretraining.pretrain import ensure

        return ensure(cfg, start_nets(cfg))
    return files


def run_fold(
    cfg: DictConfig,
    fold: Fold,
    samples: dict,
    progress: bool = True,
    desc: str = "",
    on_validate=None,
    weights: dict | None = None,
) -> FoldResult:
    """`weights`: the streams' checkpoint files (default: `start_weights`)."""
    from trip_exp.training.loop import TrainSettings

    seed, settings = int(cfg.seed), TrainSettings.from_config(cfg)
    seed_everything(seed)
    model = build_model(cfg, start_weights(cfg) if weights is None else weights)
    train_set = [samples[k] for k in fold.train]
    val_set = [samples[k] for k in fold.val]
    result = train(
        model,
        train_set,
        val_set,
        settings,
        seed,
        desc=desc or fold.name,
        progress=progress,
        on_validate=on_validate,
    )
    return tested(settings, fold, model, result, samples)


def run_folds_stacked(
    cfg: DictConfig,
    folds: list[Fold],
    samples: dict,
    progress=True,
    desc="",
    on_validate=None,
    weights: dict | None = None,
) -> list[FoldResult]:
    """`run_fold` for several folds at once (`train.stack`): each fold's net starts as
    `run_fold`'s would, and all train in one stacked computation (`stacked.train_stacked`)."""
    from trip_exp.training.loop import TrainSettings

    seed, settings = int(cfg.seed), TrainSettings.from_config(cfg)
    weights = start_weights(cfg) if weights is None else weights
    models = []
    for _ in folds:
        seed_everything(seed)  # every fold's net starts from the same draw, as one by one
        models.append(build_model(cfg, weights))
    results = train_stacked(
        models,
        [[samples[k] for k in f.train] for f in folds],
        [[samples[k] for k in f.val] for f in folds],
        settings,
        [seed] * len(folds),
        desc=desc,
        progress=progress,
        on_validate=on_validate,
    )
    trained = zip(folds, models, results, strict=True)
    return [tested(settings, f, m, r, samples) for f, m, r in trained]


def tested(settings, fold: Fold, model, result: TrainResult, samples: dict) -> FoldResult:
    """The trained net of a fold on its test floor (on `settings`' device and computation, a
    `TrainSettings`): predictions, curves and points."""
    test_set = [samples[k] for k in fold.test]
    return fold_result(fold, test_set, predict(model, test_set, settings), result)


def fold_result(fold: Fold, test_set, probs, training: TrainResult | None = None) -> FoldResult:
    frames = per_frame(test_set, probs)
    curves = scores_of(frames).curves()
    return FoldResult(
        fold=fold,
        curves=curves,
        points=operating_points(curves),
        predictions={s.key: p for s, p in zip(test_set, probs, strict=True)},
        training=training,
        trivial=trivial(test_set),
        frames=frames,
    )


def fold_from_frames(fold: Fold, frames: dict, training: TrainResult | None, trivial: dict):
    """A fold rebuilt from its saved per-frame statistics (a continued job keeps the folds it
    finished): the curves exactly as computed then, so its numbers are an uninterrupted job's."""
    curves = scores_of(frames).curves()
    return FoldResult(fold, curves, operating_points(curves), {}, training, trivial, frames)


def combined_fold(cfg: DictConfig, fold: Fold, samples: dict, predictions: dict) -> FoldResult:
    """A combining approach on one fold, from its sources' test predictions ({role: list})."""
    test_set = [samples[k] for k in fold.test]
    return fold_result(fold, test_set, of(cfg).combine(cfg, predictions, test_set))
