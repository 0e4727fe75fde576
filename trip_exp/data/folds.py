"""Cross-validation by floor: which sequences a fold tests on, and its train/validation split."""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass

import numpy as np

from .layout import DataError, Sequence

FrameKey = tuple[str, str]  # (sequence name, frame index)


@dataclass(frozen=True)
class Fold:
    name: str  # the test floor, e.g. "groundfloorCarPark"
    test: tuple[FrameKey, ...]
    train: tuple[FrameKey, ...]
    val: tuple[FrameKey, ...]


def floor_name(sequence: str) -> str:
    """The floor part of a sequence name: '2016-08-12-10-09-26_groundfloorCarPark' ->
    'groundfloorCarPark'."""
    return sequence.rsplit("_", 1)[-1]


def make_folds(
    sequences: list[Sequence], test: str | Seq[str], val_fraction: float, seed: int
) -> list[Fold]:
    """One fold per test sequence: ``test='all'`` tests every sequence in turn; a list of
    patterns gives one fold per pattern, each matching exactly one sequence name. The
    validation frames are ``round(val_fraction * n)`` of the ``n`` training-floor frames,
    drawn with ``seed`` and the fold's number."""
    if not 0 <= val_fraction < 1:
        raise DataError(f"folds.val_fraction must be in [0, 1), not {val_fraction}")
    if len(sequences) < 2:
        raise DataError("cross-validation by floor needs at least two sequences")
    names = [s.name for s in sequences]
    test_names = names if test == "all" else [_match(p, names) for p in test]
    folds = []
    for k, test_name in enumerate(test_names):
        pool = [(s.name, f.index) for s in sequences if s.name != test_name for f in s.frames]
        n_val = round(val_fraction * len(pool))
        rng = np.random.default_rng([seed, k])
        val_ids = set(rng.choice(len(pool), size=n_val, replace=False).tolist())
        folds.append(
            Fold(
                name=floor_name(test_name),
                test=tuple(
                    (s.name, f.index) for s in sequences if s.name == test_name for f in s.frames
                ),
                train=tuple(key for i, key in enumerate(pool) if i not in val_ids),
                val=tuple(key for i, key in enumerate(pool) if i in val_ids),
            )
        )
    return folds


def _match(pattern: str, names: list[str]) -> str:
    hits = [n for n in names if pattern.lower() in n.lower()]
    if len(hits) != 1:
        found = ", ".join(hits) if hits else "none"
        raise DataError(
            f"folds.test entry {pattern!r} must match exactly one sequence, matched {found}; "
            f"sequences: {', '.join(names)}"
        )
    return hits[0]
