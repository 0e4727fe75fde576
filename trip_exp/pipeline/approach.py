"""What an approach run computes from its folds: the fold-averaged curves and their operating
points (Table I's definition: the folds' curves averaged at every threshold, then the
max-F1 threshold), the validation loss the report selects grid points by, and, for an
approach that combines other approaches' nets, the configs of the runs it reads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig, OmegaConf

from trip_exp.scoring.metrics import METRICS, average, operating_points

from .fold import FoldResult


def source_config(cfg: DictConfig, fusion: str, modality: str) -> DictConfig:
    """The config of a run a combining approach reads: the same everything else."""
    from trip_exp.config import CONF_DIR

    source = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    for group, option in (("fusion", fusion), ("modality", modality)):
        node = OmegaConf.load(CONF_DIR / group / f"{option}.yaml")
        node.pop("defaults", None)  # its schema: Hydra's business, not a config value
        source[group] = node
    source.resume = True  # a finished source is read, never trained again (resume=false too)
    return source


@dataclass
class ApproachResult:
    """The approach's numbers over its folds (fractions, as computed)."""

    folds: list[FoldResult]
    curves: dict[str, np.ndarray]  # fold-averaged
    points: dict[str, dict[str, float]]  # its operating points
    val_loss: float
    trivial: dict[str, float]  # the everything-is-trip predictor, fold-averaged

    @property
    def fold_f1(self) -> dict[str, float]:
        return {r.fold.name: r.points["max_f1"]["f1"] for r in self.folds}


def summarise(folds: list[FoldResult], val_loss: float | None = None) -> ApproachResult:
    """`val_loss`: a combining approach's, which is its sources' (it trains nothing); by
    default the mean of the folds' best validation losses."""
    curves = average([r.curves for r in folds])
    if val_loss is None:
        val_loss = float(np.mean([r.training.best_val_loss for r in folds]))
    trivial = {m: float(np.mean([r.trivial[m] for r in folds])) for m in METRICS}
    return ApproachResult(folds, curves, operating_points(curves), val_loss, trivial)
