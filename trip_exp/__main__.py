"""``python -m trip_exp [overrides]``: one approach of the paper over its folds (Hydra app).

Composes fusion x modality, data, folds and profile; checks the combination; prepares the data
set (the synthetic twin is generated on first use) and the fold splits.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from .config import ConfigError, check_approach, check_overrides
from .data import DataError, data_root, discover, iter_frames, make_folds
from .data.layout import drop_frames


def prepare(cfg: DictConfig):
    """Check the approach, read and check every frame, split into folds."""
    check_approach(cfg.fusion.name, cfg.modality.name, cfg.model.name)
    root = data_root(cfg.data)
    sequences = discover(root)
    good = {
        (f.files.sequence, f.files.index)
        for f in iter_frames(sequences, cfg.data.depth_unit_m, on_bad_frame=cfg.data.on_bad_frame)
    }
    sequences = drop_frames(sequences, good)
    folds = make_folds(sequences, cfg.folds.test, cfg.folds.val_fraction, cfg.seed)
    return root, folds


def show_plan(cfg: DictConfig, root, folds) -> None:
    print(
        f"approach fusion={cfg.fusion.name} modality={cfg.modality.name}  "
        f"profile={cfg.profile.name}  folds={cfg.folds.name}  seed={cfg.seed}"
    )
    print(f"data {cfg.data.name}: {root}")
    print(f"{'test floor':<22} {'test':>5} {'train':>6} {'val':>4}")
    for fold in folds:
        print(f"{fold.name:<22} {len(fold.test):>5} {len(fold.train):>6} {len(fold.val):>4}")
    print("Data and folds are ready. Training and scoring are not part of the harness yet.")


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    try:
        root, folds = prepare(cfg)
    except (ConfigError, DataError) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    show_plan(cfg, root, folds)


if __name__ == "__main__":
    try:
        check_overrides(sys.argv[1:])
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    main()
