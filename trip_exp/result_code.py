"""Which code can change a number in `results/`: the one definition behind the code deps of
dvc.yaml's pretrain and experiment stages, the resume key's code fingerprint and the
pretrained-net cache key (tests/test_pipeline.py checks dvc.yaml and what the stages import
against it). `pipeline/` computes and returns values (it logs nothing, names no artifact,
writes no note).
The rest of the package is plumbing that decides where and how runs are logged, shown and
launched, not what they compute: `tracking/` (what runs log, their artifacts' names and
notes), `app/` (the tracked approach run's steps, plans, ETAs, launching), `report/` (its
own stage), `tools/`, and the leaf helpers `errors.py`, `progress.py`, `locking.py`;
tests/test_result_line.py checks that a plumbing edit reruns nothing."""

from __future__ import annotations

# What every experiment runs, whatever its approach. Of `data/`, the reading of a data set
# only: the twin and HHA are the data and hha stages' code, and reach an experiment as data.
SHARED = (
    "trip_exp/kernels.py",  # the SIMD level every library's kernels run at
    "trip_exp/config",
    "trip_exp/data/__init__.py",
    "trip_exp/data/layout.py",
    "trip_exp/data/folds.py",
    "trip_exp/data/dataset.py",
    "trip_exp/models",
    "trip_exp/training",
    "trip_exp/scoring",
    "trip_exp/pipeline",
    "trip_exp/approaches/__init__.py",
)
# The pretrained nets: FCN-32s trained on twin rooms it renders itself. Experiments read them
# as files (data/pretrained/*.pt), so `pretraining/` is not theirs unless they make their
# nets on demand (`model.init=twin`; the resume key then adds this).
PRETRAIN = (
    "trip_exp/kernels.py",
    "trip_exp/config",
    "trip_exp/data",
    "trip_exp/models",
    "trip_exp/training",
    "trip_exp/pretraining",
)


def approach_module(name: str) -> str:
    return f"trip_exp/approaches/{name}.py"


def pretrain_code(name: str) -> tuple[str, ...]:
    """The pretraining of an approach's own net (its entry's `pretrained`): the FCNs'
    pretraining code, the registry that says how, and the module that is its net."""
    return (*PRETRAIN, "trip_exp/approaches/__init__.py", approach_module(name))


# TripNet's AlexNet, pretrained on the same rooms (in the same stage, with its own key).
PRETRAIN_TRIPNET = pretrain_code("tripnet")


def approach_code(name: str, sources: tuple[str, ...] = ()) -> tuple[str, ...]:
    """An approach's result code: the shared code, its module, and the modules of the
    approaches whose nets it combines (`sources`; late overlay's: `none`)."""
    own = [approach_module(name)] + [approach_module(s) for s in sources]
    return SHARED + tuple(dict.fromkeys(own))


def stage_code(approaches: dict[str, tuple[str, ...]]) -> list[str]:
    """The code deps of an experiment stage that runs these approaches ({name: sources})."""
    return sorted({path for n, s in approaches.items() for path in approach_code(n, s)})
