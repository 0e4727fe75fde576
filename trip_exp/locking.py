"""One inter-process lock (flock on a file) and where the machine-local state lives: lock files
in the temp folder, the data digest cache in the user's cache folder, never in the project."""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def file_lock(path: Path) -> Iterator[None]:
    """Exclusive between processes on this machine while the block runs; ``path`` is the lock
    file, created with its folder (it stays: removing it would let a waiter lock a ghost)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def named_lock(name: str):
    """A lock for a name rather than a file (one approach's training, one pretrained net)."""
    return file_lock(Path(tempfile.gettempdir()) / f"trip_exp-{os.getuid()}" / f"{name}.lock")


def cache_dir() -> Path:
    """Machine-local caches that are safe to delete (`$XDG_CACHE_HOME/trip_exp`)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "trip_exp"
