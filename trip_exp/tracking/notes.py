"""The notes MLflow shows on an approach run and its fold runs: what the approach is, and
which row of the paper it reproduces, if any. Words only: rewording one reruns nothing."""

from __future__ import annotations

from omegaconf import DictConfig

from trip_exp.approaches import of
from trip_exp.data.folds import Fold

STREAM_TEXT = {"rgb": "colour", "d": "raw depth", "hha": "HHA"}


def approach_note(cfg: DictConfig, folds: list[Fold]) -> str:
    """What the approach is and, for an approach the paper reports, which of its rows."""
    approach = of(cfg)
    what = approach.text.format(stream=STREAM_TEXT[cfg.modality.name], cfg=cfg)
    row = " ".join(approach.row_label(cfg.modality.name))
    if approach.in_paper:
        claim = f'Reproduces Table {cfg.folds.table}, row "{row}", of McMahon et al., RA-L 2017'
    else:
        claim = (
            f'Not in McMahon et al., RA-L 2017: an exploratory row "{row}" beside Table '
            f"{cfg.folds.table}"
        )
    return (
        f"{what}.\n\n{claim} (profile `{cfg.profile.name}`, data `{cfg.data.name}`). "
        f"{len(folds)} fold(s), test floors: {', '.join(f.name for f in folds)}. Metrics are "
        "fold-averaged at the max-F1 threshold, in percent; `trivial_*` is the "
        "everything-is-trip predictor on the same frames."
    )


def fold_note(k: int, n: int, name: str, fold: Fold) -> str:
    return f"Fold {k} of {n} of {name}: test floor {fold.name}, trained on the other floors."
