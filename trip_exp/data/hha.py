"""HHA encoding of depth (Gupta et al. 2014), as their MATLAB toolbox computes it
(docs/facts.md §6).

Three channels: horizontal disparity, height above the floor, and the angle between each
pixel's surface normal and the inferred gravity direction. The work is vectorised: the
least-squares plane fits are box-filtered sums (zero padding, as MATLAB's ``conv2(.., 'same')``)
solved in closed form per pixel.

The paper's change (``floor_limit_m``, their HHA_2): the toolbox takes the floor to be the
lowest point in the image, which Kinect 2 noise puts too low. We read the paper's "limited the
ground plane to a maximum of 1.9 m below the camera" as a clamp: after the toolbox's own rule
(lowest point; 130 cm below when that is less than 90 cm below), the floor is moved up to
``floor_limit_m`` below the camera if it was further. Points below that floor get a negative
height, which saturates to 0.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from ..errors import UserError
from ..progress import bar as progress_bar
from .layout import DataError, discover, read_depth

NORMAL_RADIUS = 3  # 7 x 7 window: the normals of the angle channel
GRAVITY_RADIUS = 10  # 21 x 21 window: the normals gravity is estimated from
GRAVITY_SCHEDULE = ((45.0, 5), (15.0, 5))  # (threshold in degrees, iterations)
MIN_DEPTH_CM = 100.0  # disparity = 31000 / max(Z, 100 cm)
EIGEN_TIE = 1e-9  # eigenvalues closer than this (relative) are one, see _least_direction
NO_FLOOR_BELOW_CM = 90.0  # a lowest point closer than this below the camera is not the floor,
FALLBACK_FLOOR_CM = 130.0  # and then the floor is taken this far below
ANGLE_OFFSET = 128 - 90  # angle channel = degrees + 38


class HHAError(UserError, ValueError):
    """Bad input to the encoder; the message says which argument and why."""


def encode(depth_m, K, raw_depth_m=None, floor_limit_m=None) -> np.ndarray:
    """HHA of a filled depth map, uint8 H x W x 3 in the order disparity, height, angle.

    ``depth_m``: filled depth in metres (no zeros); ``raw_depth_m``: the sensor's depth, whose
    zeros mark the pixels the normals leave out; ``K``: 3 x 3 camera matrix for 0-based
    pixel centres (OpenCV's convention; the toolbox's 1-based matrix is this one with
    ``cx + 1, cy + 1``); ``floor_limit_m``: see the module's doc.
    """
    return encode_variants(depth_m, K, raw_depth_m, (floor_limit_m,))[0]


def encode_variants(depth_m, K, raw_depth_m=None, floor_limits=(None,)) -> list[np.ndarray]:
    """:func:`encode` for several floor limits at the cost of one: only the height differs."""
    z_cm = _check_depth(depth_m, "depth_m") * 100.0
    K = _check_K(K)
    if raw_depth_m is None:
        missing = np.zeros(z_cm.shape, bool)
    else:
        raw = np.asarray(raw_depth_m, dtype=np.float64)
        if raw.shape != z_cm.shape:
            raise HHAError(f"raw_depth_m has shape {raw.shape}, depth_m {z_cm.shape}")
        if np.isnan(raw).any() or (raw < 0).any():
            raise HHAError("raw_depth_m has NaN or negative values; 0 marks no reading")
        missing = raw == 0
    pc = point_cloud(z_cm, K)
    terms = plane_fit_terms(pc, missing)
    normals = surface_normals(terms, pc, NORMAL_RADIUS)
    gravity = gravity_direction(surface_normals(terms, pc, GRAVITY_RADIUS))
    with np.errstate(invalid="ignore"):
        cos = np.clip(np.tensordot(gravity, normals, 1), -1.0, 1.0)
    cos[np.isnan(cos)] = -1.0  # the toolbox's max(-1, NaN) = -1: undefined normals give 180
    angle = np.degrees(np.arccos(cos)) + ANGLE_OFFSET
    disparity = 31000.0 / np.maximum(pc[2], MIN_DEPTH_CM)
    out = []
    for limit in floor_limits:
        height = height_above_floor(pc, gravity, limit)
        hha = np.empty(z_cm.shape + (3,), np.uint8)
        for k, channel in enumerate((disparity, height, angle)):
            hha[..., k] = np.clip(np.round(channel), 0, 255)  # MATLAB's uint8(): round, saturate
        out.append(hha)
    return out


def _check_depth(depth, name) -> np.ndarray:
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2:
        raise HHAError(f"{name} must be 2-D (H x W), got shape {d.shape}")
    if np.isnan(d).any() or np.isinf(d).any():
        raise HHAError(f"{name} has NaN or infinite values")
    if (d < 0).any():
        raise HHAError(f"{name} has negative values (min {d.min():.3f} m)")
    if not (d > 0).any():
        raise HHAError(f"{name} is all zero: no depth to encode")
    if (d == 0).any():
        raise HHAError(f"{name} has {int((d == 0).sum())} zero pixels; fill it first (fill_depth)")
    return d


def _check_K(K) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise HHAError(
            f"K must be a 3 x 3 camera matrix with positive focal lengths, got {K.tolist()}"
        )
    return K


def point_cloud(z, K) -> np.ndarray:
    """X, Y, Z (Y down) of every pixel of the depth map ``z``, channel-first: 3 x H x W."""
    h, w = z.shape
    u = np.arange(w, dtype=np.float64)[None, :]
    v = np.arange(h, dtype=np.float64)[:, None]
    return np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


def plane_fit_terms(pc: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """Per-pixel terms of the inverse-depth plane fit a X/Z + b Y/Z + c = 1/Z, zero where depth
    is missing: the six entries of A^T A and the three of A^T b, as 9 x H x W."""
    valid = ~missing
    z = np.where(valid, pc[2], 1.0)
    one = valid.astype(np.float64)
    xz = pc[0] / z * one
    yz = pc[1] / z * one
    iz = one / z
    return np.stack([xz * xz, xz * yz, xz, yz * yz, yz, one, xz * iz, yz * iz, iz])


def surface_normals(terms: np.ndarray, pc: np.ndarray, radius: int) -> np.ndarray:
    """Unit normals (3 x H x W) of the planes fitted over a (2r+1)^2 window of valid pixels,
    NaN where the whole window is missing; oriented as the toolbox does (first n_z >= 0, then
    n . p >= 0)."""
    size = (2 * radius + 1,) * 2
    # Zero padding at the border, as MATLAB's conv2(.., 'same').
    a11, a12, a13, a22, a23, a33, b1, b2, b3 = (
        cv2.boxFilter(t, cv2.CV_64F, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
        for t in terms
    )
    # Closed-form solve of the symmetric 3 x 3 systems through the adjugate.
    c11, c12, c13 = a22 * a33 - a23 * a23, a13 * a23 - a12 * a33, a12 * a23 - a13 * a22
    c22, c23, c33 = a11 * a33 - a13 * a13, a12 * a13 - a11 * a23, a11 * a22 - a12 * a12
    det = a11 * c11 + a12 * c12 + a13 * c13
    n = np.stack(
        [
            c11 * b1 + c12 * b2 + c13 * b3,
            c12 * b1 + c22 * b2 + c23 * b3,
            c13 * b1 + c23 * b2 + c33 * b3,
        ]
    )
    # adj b / det normalised is adj b * sign(det) / |adj b|; 0/0 (no valid pixel) stays NaN.
    with np.errstate(divide="ignore", invalid="ignore"):
        n *= np.sign(det) / np.sqrt(np.einsum("i...,i...->...", n, n))
    n *= np.where(n[2] < 0, -1.0, 1.0)
    n *= np.where(np.einsum("i...,i...->...", n, pc) < 0, -1.0, 1.0)
    # Running box sums leave round-off where a window holds no valid pixel at all; the
    # toolbox's direct sums give exact zeros there, hence no normal. The count is exact.
    n[:, a33 < 0.5] = np.nan
    return n


def gravity_direction(normals: np.ndarray) -> np.ndarray:
    """The toolbox's gravity: from y = (0, 1, 0), iterate: floor-like normals (|n.y| > cos t)
    against wall-like ones (|n.y| < sin t); y = the eigenvector of the smallest eigenvalue of
    sum(wall n n^T) - sum(floor n n^T), its sign kept."""
    nn = normals.reshape(3, -1)
    nn = nn[:, ~np.isnan(nn[0])]
    # The six distinct products n_i n_j once, so each iteration is one weighted sum.
    outer = np.stack(
        [nn[0] * nn[0], nn[0] * nn[1], nn[0] * nn[2], nn[1] * nn[1], nn[1] * nn[2], nn[2] * nn[2]]
    )
    y = np.array([0.0, 1.0, 0.0])
    for thresh, iterations in GRAVITY_SCHEDULE:
        cos_t, sin_t = np.cos(np.radians(thresh)), np.sin(np.radians(thresh))
        for _ in range(iterations):
            sim = np.abs(y[0] * nn[0] + y[1] * nn[1] + y[2] * nn[2])
            weight = (sim < sin_t).astype(np.float64) - (sim > cos_t)
            # numpy's pairwise sum, not BLAS: its order is the same whichever kernel a CPU gets.
            s11, s12, s13, s22, s23, s33 = (outer * weight).sum(axis=1)
            A = np.array([[s11, s12, s13], [s12, s22, s23], [s13, s23, s33]])
            new = _least_direction(A, y)
            y = new * (1.0 if y @ new >= 0 else -1.0)
    return y


def _least_direction(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The eigenvector of A's smallest eigenvalue; when that eigenvalue is (nearly) repeated,
    the direction in its eigenspace closest to the current estimate ``y``.

    A tie means the scene does not say where gravity lies within that space (a single wall
    ahead, no floor): any vector of it is an eigenvector, and which one LAPACK returns follows
    round-off, so another CPU tipped gravity another way. Keeping the estimate's own direction
    changes nothing that the normals determine and is the same answer everywhere."""
    values, vectors = np.linalg.eigh(A)
    scale = max(float(np.abs(values).max()), 1.0)
    tied = vectors[:, values <= values[0] + EIGEN_TIE * scale]
    if tied.shape[1] == 1:
        return vectors[:, 0]
    inside = tied @ (tied.T @ y)
    norm = float(np.sqrt(inside @ inside))
    return inside / norm if norm > 1e-6 else vectors[:, 0]


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation taking unit vector ``a`` to ``b`` about a x b (identity when they are within
    0.1 degrees, as the toolbox)."""
    axis = np.cross(a, b)
    angle = np.arccos(np.clip(a @ b, -1.0, 1.0))
    if np.degrees(angle) <= 0.1:
        return np.eye(3)
    axis /= np.linalg.norm(axis)
    S = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * S + (1 - np.cos(angle)) * S @ S


def height_above_floor(pc, gravity, floor_limit_m=None) -> np.ndarray:
    """Height in cm above the floor, measured along gravity."""
    R = rotation_between(np.array([0.0, 1.0, 0.0]), gravity)
    height = -np.tensordot(R[:, 1], pc, 1)  # y of the cloud rotated so gravity is y, upwards
    floor = height.min()
    if floor > -NO_FLOOR_BELOW_CM:
        floor = -FALLBACK_FLOOR_CM
    if floor_limit_m is not None:
        floor = max(floor, -100.0 * float(floor_limit_m))
    return height - floor


def fill_depth(raw_m: np.ndarray) -> np.ndarray:
    """Fill the holes of a raw depth map with the nearest reading (a simple stand-in for the
    NYU toolbox's colourisation fill, which the trip data set's pipeline did not publish)."""
    raw = np.asarray(raw_m, dtype=np.float64)
    missing = raw == 0
    if not missing.any():
        return raw
    if missing.all():
        raise HHAError("raw depth is all zero: no depth to encode")
    import scipy.ndimage

    idx = scipy.ndimage.distance_transform_edt(missing, return_distances=False, return_indices=True)
    return raw[tuple(idx)]


# --- HHA folders for a data set in the real layout ---------------------------------------------

HHA_VERSION = 1


def kinect2_matrix(height: int, width: int) -> np.ndarray:
    """Kinect-2-like colour intrinsics (1920 x 1080, f = 1060 px) scaled to ``width`` x
    ``height``, 0-based pixel centres."""
    sx, sy = width / 1920.0, height / 1080.0
    return np.array(
        [[1060.0 * sx, 0.0, 959.5 * sx], [0.0, 1060.0 * sy, 539.5 * sy], [0.0, 0.0, 1.0]]
    )


def hha_folders(floor_limit_m) -> list[tuple[str, float | None]]:
    """``HHA`` (the toolbox's floor) and, given a floor limit, ``HHA_2`` with it."""
    return [("HHA", None)] + ([("HHA_2", float(floor_limit_m))] if floor_limit_m else [])


def hha_file(seq_dir: Path, folder: str, index: str, stamp: str) -> Path:
    return Path(seq_dir) / folder / f"HHAimg_{index}_{stamp}.png"


def prepare_folders(seq_dir: Path, floor_limit_m, depth_unit_m, K) -> None:
    """Make a sequence's HHA folders. Each records in ``hha.json`` how it was made (floor
    limit, depth unit, camera); a folder made another way is emptied, never mixed."""
    camera = None if K is None else np.asarray(K, float).tolist()
    for name, limit in hha_folders(floor_limit_m):
        params = {
            "version": HHA_VERSION,
            "floor_limit_m": limit,
            "depth_unit_m": depth_unit_m,
            "K": camera,
        }
        folder, record = Path(seq_dir) / name, Path(seq_dir) / name / "hha.json"
        if record.is_file() and json.loads(record.read_text()) == params:
            continue
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        record.write_text(json.dumps(params) + "\n")


def write_images(raw_m: np.ndarray, K, outs) -> None:
    """Encode raw depth (holes filled by :func:`fill_depth`) for each ``(file, floor limit)``
    of ``outs`` and write the files atomically, BGR on disk so that R = disparity."""
    images = encode_variants(fill_depth(raw_m), K, raw_m, [limit for _, limit in outs])
    for (out, _), img in zip(outs, images, strict=True):
        tmp = f"{out}.tmp.png"
        cv2.imwrite(tmp, cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        os.replace(tmp, out)


def write_hha(root, K=None, floor_limit_m=None, depth_unit_m=0.001, jobs=1, out=None) -> int:
    """Write ``HHA/`` (and, with a floor limit, ``HHA_2/``) for every sequence under ``root``,
    skipping frames already up to date; returns how many frames were encoded. ``K`` None:
    Kinect-2-like intrinsics at each frame's size. ``out``: write ``out/<sequence>/HHA*/``
    instead of inside the data set (which then stays read-only; `data.hha_root` reads it)."""
    K = None if K is None else np.asarray(K, float).tolist()
    out = None if out is None else Path(out)
    tasks = [
        (depth, outs, K, depth_unit_m)
        for depth, outs in outputs_to_encode(Path(root), floor_limit_m, depth_unit_m, K, out)
    ]
    bar = dict(total=len(tasks), desc="HHA", unit="frame")
    if jobs > 1 and len(tasks) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs) as pool:
            for _ in progress_bar(pool.imap_unordered(encode_frame, tasks), **bar):
                pass
    else:
        for task in progress_bar(tasks, **bar):
            encode_frame(task)
    return len(tasks)


def outputs_to_encode(root: Path, floor_limit_m, depth_unit_m, K=None, out: Path | None = None):
    """Prepare each sequence's HHA folders (`prepare_folders`: those made with other settings
    are emptied), then list (depth file, [(HHA file, floor limit), ...]) for every frame whose
    HHA is missing or older than its depth."""
    todo = []
    for seq in discover(root):
        seq_out = seq.path if out is None else out / seq.name
        prepare_folders(seq_out, floor_limit_m, depth_unit_m, K)
        for f in seq.frames:
            if f.depth is None:
                continue
            stamp = f.colour.stem.split("_", 2)[2]
            made = f.depth.stat().st_mtime
            outs = [
                (str(hha_file(seq_out, name, f.index, stamp)), limit)
                for name, limit in hha_folders(floor_limit_m)
            ]
            outs = [
                (o, lim) for o, lim in outs if not os.path.exists(o) or os.path.getmtime(o) < made
            ]
            if outs:
                todo.append((str(f.depth), outs))
    return todo


def encode_frame(task) -> None:
    """Encode one frame's depth file into its HHA files."""
    depth_file, outs, K, depth_unit_m = task
    raw = read_depth(Path(depth_file), depth_unit_m)
    K = kinect2_matrix(*raw.shape) if K is None else np.array(K)
    try:
        write_images(raw, K, outs)
    except HHAError as err:
        raise DataError(f"{depth_file}: {err}") from None
