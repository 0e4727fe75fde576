"""Data: the real layout's reader, the synthetic twin, and the fold splits."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..config import PROJECT_ROOT
from .folds import Fold, make_folds
from .layout import DataError, Frame, FrameFiles, Sequence, discover, iter_frames, read_frame

if TYPE_CHECKING:  # omegaconf stays out of light commands such as evaluate
    from omegaconf import DictConfig

__all__ = [
    "DataError",
    "Fold",
    "Frame",
    "FrameFiles",
    "Sequence",
    "configured_root",
    "data_root",
    "discover",
    "iter_frames",
    "make_folds",
    "read_frame",
]


def configured_root(data: DictConfig) -> Path | None:
    """`data.root` checked without reading anything: None for the twin (generated)."""
    from omegaconf import MissingMandatoryValue

    try:
        root = data.root
    except MissingMandatoryValue:
        raise DataError(
            f"data.root is not set: pass data.root=/path/to/the/{data.name} folder"
        ) from None
    if root is None:
        if data.name != "synthetic":
            raise DataError(f"data.root is not set for data={data.name}")
        return None
    root = Path(root).expanduser()
    if not root.is_dir():
        raise DataError(f"data set root {root} does not exist or is not a folder")
    return root


def check_data_set(data: DictConfig) -> None:
    """The data set's layout checked (folders and file names, no pixels read), so that a data
    set that cannot be run stops before the tracking store or an experiment is created."""
    root = configured_root(data)
    if root is not None:
        discover(root, data.get("hha_root"))


def data_root(data: DictConfig) -> Path:
    """The data set folder a config names; for the twin, generated on first use."""
    root = configured_root(data)
    if root is not None:
        return root
    from .twin import cached_twin

    return cached_twin(*_twin_spec(data))


def existing_root(data: DictConfig) -> Path | None:
    """The data set folder, or None for a twin not generated yet (nothing is generated)."""
    root = configured_root(data)
    if root is not None:
        return root
    from .twin import twin_folder

    folder = twin_folder(*_twin_spec(data))
    return folder if (folder / "twin.json").is_file() else None


def _twin_spec(data: DictConfig):
    from .twin import TwinSpec

    try:
        spec = TwinSpec(int(data.seed), int(data.height), int(data.width), tuple(data.frames))
    except ValueError as err:
        raise DataError(f"data: {err}") from None
    cache = Path(data.cache_dir)
    return spec, cache if cache.is_absolute() else PROJECT_ROOT / cache
