"""One approach over its folds: read the frames once, then per fold train on the training
floors, keep the lowest-validation-loss snapshot, predict the test floor and score it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig

from .config import check_approach
from .data import data_root, discover, iter_frames, make_folds
from .data.dataset import Sample, make_samples, stream_modalities
from .data.folds import Fold
from .data.layout import drop_frames
from .metrics import Scores, object_pixels, operating_points
from .models import build_model
from .train import TrainResult, predict, train


@dataclass
class FoldResult:
    fold: Fold
    curves: dict[str, np.ndarray]
    points: dict[str, dict[str, float]]
    predictions: dict[tuple[str, str], np.ndarray]  # test frame key -> trip probabilities
    training: TrainResult | None = None
    extras: dict = field(default_factory=dict)


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)  # the only generator training draws from (init, dropout)


def load(cfg: DictConfig):
    """Check the approach, read every frame once, split the folds, make the samples."""
    check_approach(cfg.fusion.name, cfg.modality.name, cfg.model.name)
    root = data_root(cfg.data)
    sequences = discover(root)
    modalities = stream_modalities(cfg.fusion.name, cfg.modality.name)
    hha_dirs = [cfg.data.hha_folder] if "hha" in modalities else []
    frames = list(
        iter_frames(sequences, cfg.data.depth_unit_m, hha_dirs, on_bad_frame=cfg.data.on_bad_frame)
    )
    sequences = drop_frames(sequences, {(f.files.sequence, f.files.index) for f in frames})
    folds = make_folds(sequences, cfg.folds.test, cfg.folds.val_fraction, int(cfg.seed))
    size = (int(cfg.profile.input.height), int(cfg.profile.input.width))
    samples = make_samples(
        frames, modalities, size, cfg.data.hha_folder, float(cfg.profile.input_scale)
    )
    for s in samples.values():  # scored in every run: keep indices, not masks
        s.objects = object_pixels(s.objects)
    return root, folds, samples


def score(samples: list[Sample], predictions: list[np.ndarray]) -> Scores:
    scores = Scores()
    for s, prob in zip(samples, predictions, strict=True):
        scores.add(prob, s.labels, s.objects)
    return scores


def run_fold(
    cfg: DictConfig, fold: Fold, samples: dict, progress: bool = True, desc: str = ""
) -> FoldResult:
    seed = int(cfg.seed)
    seed_everything(seed)
    model = build_model(cfg)
    train_set = [samples[k] for k in fold.train]
    val_set = [samples[k] for k in fold.val]
    test_set = [samples[k] for k in fold.test]
    result = train(model, train_set, val_set, cfg, seed, desc=desc or fold.name, progress=progress)
    probs = predict(model, test_set, cfg)
    curves = score(test_set, probs).curves()
    return FoldResult(
        fold=fold,
        curves=curves,
        points=operating_points(curves),
        predictions={s.key: p for s, p in zip(test_set, probs, strict=True)},
        training=result,
    )
