"""Cross-validation by floor and the Table II split."""

from __future__ import annotations

from pathlib import Path

import pytest

from trip_exp.data import DataError, FrameFiles, Sequence, make_folds
from trip_exp.data.twin import DEFAULT_FRAMES, SEQUENCES


def sequences(counts=DEFAULT_FRAMES):
    out = []
    for name, n in zip(SEQUENCES, counts, strict=True):
        frames = tuple(
            FrameFiles(name, f"{i:04d}-1", Path(f"{name}/c{i}.png"), None, None) for i in range(n)
        )
        out.append(Sequence(name, Path(name), frames))
    return out


def test_by_floor_matches_the_authors_split_sizes():
    folds = make_folds(sequences(), "all", 0.1, seed=0)
    assert [f.name for f in folds] == [
        "groundfloorCarPark",
        "2ndFloorCarPark",
        "4thFloorApartments",
        "7thFloorApartments",
    ]
    assert [len(f.test) for f in folds] == [30, 32, 40, 16]
    assert [len(f.train) for f in folds] == [79, 77, 70, 92]  # docs/facts.md §2
    assert [len(f.val) for f in folds] == [9, 9, 8, 10]


def test_folds_are_disjoint_and_cover_everything():
    seqs = sequences()
    every = {(s.name, f.index) for s in seqs for f in s.frames}
    for fold in make_folds(seqs, "all", 0.1, seed=3):
        test, train, val = set(fold.test), set(fold.train), set(fold.val)
        assert not test & train and not test & val and not train & val
        assert test | train | val == every
        assert {name for name, _ in test} == {next(n for n in SEQUENCES if n.endswith(fold.name))}


def test_validation_frames_are_seeded():
    a = make_folds(sequences(), "all", 0.1, seed=0)
    b = make_folds(sequences(), "all", 0.1, seed=0)
    c = make_folds(sequences(), "all", 0.1, seed=1)
    assert a == b
    assert [f.val for f in a] != [f.val for f in c]


def test_ground_floor_split_for_table_two():
    (fold,) = make_folds(sequences(), ["groundfloor"], 0.1, seed=0)
    assert fold.name == "groundfloorCarPark"
    assert len(fold.test) == 30 and len(fold.train) + len(fold.val) == 88


def test_a_pattern_must_match_one_sequence():
    with pytest.raises(DataError, match="'Floor' must match exactly one sequence, matched .*"):
        make_folds(sequences(), ["Floor"], 0.1, seed=0)
    with pytest.raises(DataError, match="'roof' must match exactly one sequence, matched none"):
        make_folds(sequences(), ["roof"], 0.1, seed=0)


def test_bad_val_fraction():
    with pytest.raises(DataError, match="folds.val_fraction must be in"):
        make_folds(sequences(), "all", 1.5, seed=0)
