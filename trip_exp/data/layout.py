"""Reader for the Trip data set's on-disk layout (docs/facts.md §1), shared by the real set
and the twin.

A data set root holds one folder per floor sequence; each sequence holds
``colour/colourimg_<idx>_<stamp>.png``, ``depth/depthimg_<idx>_<stamp>.png``,
``labels/colourimg_<idx>_<stamp>_objects.mat`` and, optionally, ``HHA/`` and ``HHA_2/``
(``HHAimg_<idx>_*.png``). Files are paired by ``<idx>``. Every problem a user can cause is
reported as one :class:`DataError` that names the file.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import scipy.io

from ..errors import UserError

COLOUR_DIR, DEPTH_DIR, LABEL_DIR = "colour", "depth", "labels"
HHA_DIRS = ("HHA", "HHA_2")
COLOUR_RE = re.compile(r"^colourimg_(?P<idx>[^_]+)_(?P<stamp>.+)\.png$")
DEPTH_RE = re.compile(r"^depthimg_(?P<idx>[^_]+)_(?P<stamp>.+)\.png$")
LABEL_RE = re.compile(r"^colourimg_(?P<idx>[^_]+)_(?P<stamp>.+)_objects\.mat$")
HHA_RE = re.compile(r"^HHAimg_(?P<idx>[^_]+)_.*\.png$")


class DataError(UserError, ValueError):
    """A data set problem a user can fix; the message names the file or folder."""


@dataclass(frozen=True)
class FrameFiles:
    """The files of one labelled frame; ``hha`` maps folder name (HHA, HHA_2) to file."""

    sequence: str
    index: str
    colour: Path
    depth: Path | None  # None: missing, reported when the frame is read
    label: Path | None
    hha: dict[str, Path] = field(default_factory=dict)

    @property
    def stem(self) -> str:
        return self.colour.stem


@dataclass(frozen=True)
class Sequence:
    name: str
    path: Path
    frames: tuple[FrameFiles, ...]


@dataclass
class Frame:
    """One frame in memory: colour RGB uint8, depth in metres (0 = no reading), labels."""

    files: FrameFiles
    colour: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    objects: np.ndarray  # bool, N x H x W, one mask per labelled hazard
    hha: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.labels.shape


def discover(root: str | Path, hha_root: str | Path | None = None) -> list[Sequence]:
    """Find the sequences under ``root`` and pair their files by frame index.

    A sequence is any sub-folder with a ``colour`` folder; they are sorted by name, which for
    the real set (timestamped names) is recording order. HHA folders are looked for in each
    sequence, or in ``hha_root/<sequence>/`` when given (HHA written beside a read-only set).
    """
    root = Path(root)
    if hha_root is not None and not Path(hha_root).is_dir():
        raise DataError(
            f"HHA root {hha_root} does not exist: run `python -m trip_exp.data hha "
            f"{root} --out {hha_root}`"
        )
    if not root.is_dir():
        raise DataError(f"data set root {root} does not exist or is not a folder")
    seq_dirs = sorted(p for p in root.iterdir() if (p / COLOUR_DIR).is_dir())
    for p in sorted(root.iterdir()):
        _check_not_half_a_sequence(p)
    if not seq_dirs:
        raise DataError(f"no sequences under {root}: expected sub-folders with a '{COLOUR_DIR}/'")
    return [
        _discover_sequence(p, None if hha_root is None else Path(hha_root) / p.name)
        for p in seq_dirs
    ]


def _check_not_half_a_sequence(path: Path) -> None:
    # A floor whose colour folder is missing or misnamed would otherwise vanish without a word,
    # and the by-floor cross-validation would quietly have one fold fewer.
    if path.name.startswith(".") or not path.is_dir() or (path / COLOUR_DIR).is_dir():
        return
    subs = {p.name for p in path.iterdir() if p.is_dir()}
    if subs & {DEPTH_DIR, LABEL_DIR, *HHA_DIRS}:
        raise DataError(
            f"sequence {path} has no '{COLOUR_DIR}/' folder (it has {', '.join(sorted(subs))}/); "
            f"move the sequence out of the data set root to leave it out"
        )


def _index_folder(folder: Path, pattern: re.Pattern) -> dict[str, Path]:
    found: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        m = pattern.match(p.name)
        if not m:
            continue
        idx = m.group("idx")
        if idx in found:
            raise DataError(f"two files for frame {idx} in {folder}: {found[idx].name}, {p.name}")
        found[idx] = p
    return found


def _discover_sequence(path: Path, hha_dir: Path | None = None) -> Sequence:
    for sub in (DEPTH_DIR, LABEL_DIR):
        if not (path / sub).is_dir():
            raise DataError(f"sequence {path} has no '{sub}/' folder")
    colour = _index_folder(path / COLOUR_DIR, COLOUR_RE)
    if not colour:
        raise DataError(f"no colour frames (colourimg_<idx>_<stamp>.png) in {path / COLOUR_DIR}")
    depth = _index_folder(path / DEPTH_DIR, DEPTH_RE)
    labels = _index_folder(path / LABEL_DIR, LABEL_RE)
    hha_dir = path if hha_dir is None else hha_dir
    hha = {d: _index_folder(hha_dir / d, HHA_RE) for d in HHA_DIRS if (hha_dir / d).is_dir()}
    frames = []
    for idx, colour_file in colour.items():
        frame_hha = {d: files[idx] for d, files in hha.items() if idx in files}
        frames.append(
            FrameFiles(path.name, idx, colour_file, depth.get(idx), labels.get(idx), frame_hha)
        )
    return Sequence(path.name, path, tuple(frames))


def _read_png(path: Path, channels: int, dtypes: tuple) -> np.ndarray:
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as err:
        raise DataError(f"cannot read {path}: {err}") from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None or not _png_complete(data):
        raise DataError(f"cannot decode {path}: not a PNG or truncated")
    got = 1 if img.ndim == 2 else img.shape[2]
    if got != channels or img.dtype not in dtypes:
        raise DataError(
            f"{path} has {got} channel(s) of {img.dtype}; expected {channels} of "
            + " or ".join(np.dtype(d).name for d in dtypes)
        )
    return img


def _png_complete(data: np.ndarray) -> bool:
    # OpenCV decodes a truncated PNG into a partly grey image with only a warning; a complete
    # PNG ends with the IEND chunk (its 4-byte type then the 4-byte CRC).
    return data.size >= 12 and bytes(data[-8:-4]) == b"IEND"


def read_colour(path: Path) -> np.ndarray:
    return cv2.cvtColor(_read_png(path, 3, (np.uint8,)), cv2.COLOR_BGR2RGB)


def read_depth(path: Path, depth_unit_m: float, depth8_unit_m: float | None = None) -> np.ndarray:
    """Depth in metres as float32; 0 stays 0 (no reading). 16-bit PNGs are in units of
    ``depth_unit_m``; 8-bit ones only when ``depth8_unit_m`` says what their unit is."""
    units = _read_png(path, 1, (np.uint16, np.uint8))
    if units.dtype == np.uint8:
        if depth8_unit_m is None:
            raise DataError(
                f"{path} is 8-bit depth, which cannot hold millimetres (the Trip data set's "
                f"depth is 16-bit); set data.depth8_unit_m to the metres per 8-bit unit to use it"
            )
        return depth_from_units(units, depth8_unit_m)
    return depth_from_units(units, depth_unit_m)


def depth_from_units(units: np.ndarray, depth_unit_m: float) -> np.ndarray:
    return units.astype(np.float32) * np.float32(depth_unit_m)


def read_hha(path: Path) -> np.ndarray:
    """HHA as uint8 H x W x 3 in the order disparity, height, angle (stored as R, G, B)."""
    return cv2.cvtColor(_read_png(path, 3, (np.uint8,)), cv2.COLOR_BGR2RGB)


def read_labels(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``binary_labels`` (uint8 0/1) and the object masks (bool N x H x W) of a label file.

    The ``objects`` struct's field names are not published, so masks are found by shape: any
    H x W (or H x W x N) array inside it. Without any, connected components of the labels.
    """
    try:
        mat = scipy.io.loadmat(path)
    except Exception as err:  # scipy raises several types for corrupt files
        raise DataError(f"cannot read label file {path}: {err}") from None
    if "binary_labels" not in mat:
        keys = ", ".join(k for k in mat if not k.startswith("__")) or "none"
        raise DataError(f"label file {path} has no 'binary_labels' (variables: {keys})")
    labels = np.asarray(mat["binary_labels"])
    if labels.ndim != 2 or labels.dtype.kind not in "biu":
        raise DataError(f"'binary_labels' in {path} is {labels.dtype} {labels.shape}; need H x W")
    if labels.size and labels.min() < 0:
        raise DataError(
            f"'binary_labels' in {path} has negative values (min {labels.min()}); "
            f"need 0 (no trip hazard) and 1 (trip hazard)"
        )
    labels = np.ascontiguousarray(labels > 0, dtype=np.uint8)  # MATLAB arrays come F-ordered
    masks = [m for m in _masks_in(mat.get("objects"), labels.shape) if m.any()]
    if masks:
        objects = np.stack(masks)
    elif other := _array_shapes(mat.get("objects")):
        raise DataError(
            f"'objects' in {path} holds arrays of shape {', '.join(map(str, other))}, none of "
            f"them a mask of the labels' size {labels.shape}"
        )
    else:  # no objects (or all empty): the labels' connected components
        count, comp = cv2.connectedComponents(labels, connectivity=8)
        objects = comp[None] == np.arange(1, count)[:, None, None]
    return labels, objects


def _masks_in(value, shape: tuple[int, int]) -> Iterator[np.ndarray]:
    if value is None:
        return
    if isinstance(value, np.ndarray) and value.dtype.names:
        for record in value.flat:
            for name in value.dtype.names:
                yield from _masks_in(record[name], shape)
    elif isinstance(value, np.ndarray) and value.dtype == object:
        for item in value.flat:
            yield from _masks_in(item, shape)
    elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        if value.shape == shape:
            yield value > 0
        elif value.ndim == 3 and value.shape[:2] == shape:
            yield from (value[..., i] > 0 for i in range(value.shape[2]))


def _array_shapes(value) -> list[tuple]:
    """The shapes of the mask-like numeric arrays anywhere inside a loaded MATLAB value: 2-D
    or 3-D, not a list of points (N x 2, such as a polygon)."""
    if isinstance(value, np.ndarray) and value.dtype.names:
        return [s for r in value.flat for n in value.dtype.names for s in _array_shapes(r[n])]
    if isinstance(value, np.ndarray) and value.dtype == object:
        return [s for item in value.flat for s in _array_shapes(item)]
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf" and value.ndim in (2, 3):
        return [value.shape] if min(value.shape[:2]) > 2 else []
    return []


def png_size(path: Path) -> tuple[int, int]:
    """(height, width) from a PNG's header, without decoding it."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError as err:
        raise DataError(f"cannot read {path}: {err}") from None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n":
        raise DataError(f"cannot decode {path}: not a PNG or truncated")
    return int.from_bytes(head[20:24], "big"), int.from_bytes(head[16:20], "big")


def read_frame(
    files: FrameFiles,
    depth_unit_m: float,
    hha_dirs: Iterable[str] = (),
    depth8_unit_m: float | None = None,
) -> Frame:
    """Read and check one frame. ``hha_dirs`` names the HHA folders that must be present."""
    seq_dir = files.colour.parent.parent
    if files.label is None:
        expected = seq_dir / LABEL_DIR / f"{files.stem}_objects.mat"
        raise DataError(f"colour frame {files.colour} has no label file {expected}")
    if files.depth is None:
        expected = seq_dir / DEPTH_DIR / f"depthimg_{files.index}_*.png"
        raise DataError(f"colour frame {files.colour} has no depth file {expected}")
    colour = read_colour(files.colour)
    depth = read_depth(files.depth, depth_unit_m, depth8_unit_m)
    labels, objects = read_labels(files.label)
    hha = {}
    for d in hha_dirs:
        if d not in files.hha:
            raise DataError(
                f"no {d} image for {files.colour} in {seq_dir / d}; "
                f"run `python -m trip_exp.data hha {seq_dir.parent}`"
            )
        hha[d] = read_hha(files.hha[d])
    sizes = {files.colour: colour.shape[:2], files.depth: depth.shape, files.label: labels.shape}
    sizes.update({files.hha[d]: img.shape[:2] for d, img in hha.items()})
    if len(set(sizes.values())) > 1:
        listed = ", ".join(f"{p.name} {h}x{w}" for p, (h, w) in sizes.items())
        raise DataError(
            f"modalities of frame {files.index} in {files.sequence} differ in size: {listed}"
        )
    return Frame(files, colour, depth, labels, objects, hha)


def iter_frames(
    sequences: Iterable[Sequence],
    depth_unit_m: float,
    hha_dirs: Iterable[str] = (),
    on_bad_frame: str = "error",
    depth8_unit_m: float | None = None,
) -> Iterator[Frame]:
    """Read every frame; with ``on_bad_frame='skip'`` bad frames are left out and listed in
    one warning at the end, otherwise the first bad frame stops with its :class:`DataError`."""
    if on_bad_frame not in ("error", "skip"):
        raise DataError(f"data.on_bad_frame must be 'error' or 'skip', not {on_bad_frame!r}")
    hha_dirs = tuple(hha_dirs)
    bad = []
    for seq in sequences:
        for files in seq.frames:
            try:
                yield read_frame(files, depth_unit_m, hha_dirs, depth8_unit_m)
            except DataError as err:
                if on_bad_frame == "error":
                    raise
                bad.append(str(err))
    if bad:
        warnings.warn(f"skipped {len(bad)} bad frame(s):\n  " + "\n  ".join(bad), stacklevel=2)


def drop_frames(sequences: list[Sequence], keep: set[tuple[str, str]]) -> list[Sequence]:
    """The sequences with only the frames whose (sequence, index) is in ``keep``."""
    return [
        replace(s, frames=tuple(f for f in s.frames if (f.sequence, f.index) in keep))
        for s in sequences
    ]
