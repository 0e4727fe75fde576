"""Writing the twin in the real layout (colour, depth, labels, HHA), cached by its spec, with
previews."""

from __future__ import annotations

import io
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import scipy.io

from ...progress import bar as progress_bar
from ..hha import hha_file, hha_folders, kinect2_matrix, prepare_folders, write_images
from ..layout import depth_from_units
from .floors import build_floor, camera_for_frame, floor_style
from .raycast import render
from .scene import (
    _MAT_HEADER,
    DEFAULT_FRAMES,
    DEPTH_UNIT_M,
    KINECT_RANGE_M,
    PAPER_FLOOR_LIMIT_M,
    SEQUENCES,
    SYNTH_VERSION,
    Scene,
)
from .sensor import label, sense_depth, shade

# --- writing the data set -----------------------------------------------------------------------


@dataclass(frozen=True)
class TwinSpec:
    seed: int = 0
    height: int = 540
    width: int = 960
    frames: tuple[int, ...] = DEFAULT_FRAMES

    def __post_init__(self):
        if len(self.frames) != len(SEQUENCES) or min(self.frames) < 1:
            raise ValueError(f"frames must be {len(SEQUENCES)} positive counts, got {self.frames}")
        if self.height < 16 or self.width < 16:
            raise ValueError(
                f"height and width must be at least 16, got {self.height} x {self.width}"
            )


def render_frame(spec: TwinSpec, floor: int, index: int, scene: Scene | None = None):
    """Colour, depth (m), labels, masks, kinds and the camera of one frame of the twin."""
    scene = scene if scene is not None else floor_scene(spec, floor)
    rng = np.random.default_rng([spec.seed, floor, 1, index])
    cam = camera_for_frame(scene, rng, spec.height, spec.width)
    r = render(scene, cam)
    colour = shade(scene, cam, r, rng)
    depth = sense_depth(scene, r, rng)
    labels, masks, kinds = label(scene, r)
    return colour, depth, labels, masks, kinds, cam


def floor_scene(spec: TwinSpec, floor: int) -> Scene:
    style = floor_style(SEQUENCES[floor])
    return build_floor(style, np.random.default_rng([spec.seed, floor, 0]))


def frame_names(floor: int, index: int) -> tuple[str, str]:
    """(<idx>, <stamp>) like the real files': frames every 0.5 s of a 30 fps video."""
    frame_no = 15 * index + 7 * floor + 3
    stamp = 1470960566_000000 + floor * 900_000000 + index * 500_000
    return f"{frame_no:04d}-{index % 9 + 1}", f"{stamp}"


def write_frame(seq_dir: Path, idx: str, stamp: str, colour, depth, labels, masks, kinds):
    cv2.imwrite(
        str(seq_dir / "colour" / f"colourimg_{idx}_{stamp}.png"),
        cv2.cvtColor(colour, cv2.COLOR_RGB2BGR),
    )
    depth_units = np.round(depth / DEPTH_UNIT_M).astype(np.uint16)
    cv2.imwrite(str(seq_dir / "depth" / f"depthimg_{idx}_{stamp}.png"), depth_units)
    write_label_mat(
        seq_dir / "labels" / f"colourimg_{idx}_{stamp}_objects.mat", labels, masks, kinds
    )
    return depth_units


def write_label_mat(path: Path, labels, masks, kinds) -> None:
    """A label file like the Object Labelling Tool's: ``binary_labels`` and an ``objects``
    struct array whose third field is each object's mask. The header carries no date, so the
    same labels give the same bytes."""
    objects = np.zeros((1, len(masks)), dtype=[("name", "O"), ("bbox", "O"), ("mask", "O")])
    for i, (mask, kind) in enumerate(zip(masks, kinds, strict=True)):
        ys, xs = np.nonzero(mask)
        objects[0, i] = (
            kind,
            np.array([xs.min(), ys.min(), xs.max(), ys.max()], float) + 1,
            mask.astype(np.uint8),
        )
    buf = io.BytesIO()
    scipy.io.savemat(
        buf, {"binary_labels": labels.astype(np.uint8), "objects": objects}, do_compression=True
    )
    data = bytearray(buf.getvalue())
    data[:116] = _MAT_HEADER
    path.write_bytes(bytes(data))


def generate(
    spec: TwinSpec,
    out: Path,
    preview: bool = False,
    jobs: int = 1,
    force: bool = False,
    progress: bool = True,
    hha: bool = True,
) -> Path:
    """Write the twin under ``out`` in the real layout, with ``HHA/`` and ``HHA_2/`` unless
    ``hha`` is False. It is written to a temporary folder beside ``out`` and moved into place
    at the end, so a crash leaves no half data set."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not force:
        raise FileExistsError(f"{out} exists and is not empty; pass --force to replace it")
    remove_dead_partials(out)
    tmp = out.with_name(f"{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        _render(spec, tmp, jobs, preview, progress, hha)
    except BaseException:  # Ctrl-C, SIGTERM, a full disk: no half twin is left behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out


def remove_dead_partials(out: Path) -> None:
    """Half-rendered twins of processes that are gone (SIGKILL): never reused, so removed."""
    for old in out.parent.glob(f"{out.name}.partial-*"):
        pid = old.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(old, ignore_errors=True)


def _render(spec: TwinSpec, tmp: Path, jobs: int, preview: bool, progress: bool, hha: bool):
    for name in SEQUENCES:
        for sub in ("colour", "depth", "labels"):
            (tmp / name / sub).mkdir(parents=True)
        if hha:
            prepare_folders(tmp / name, PAPER_FLOOR_LIMIT_M, DEPTH_UNIT_M, twin_camera(spec))
    tasks = [(spec, f, i, str(tmp), hha) for f, n in enumerate(spec.frames) for i in range(n)]
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs) as pool:
            for _ in _bar(pool.imap(_frame_task, tasks, chunksize=2), len(tasks), progress):
                pass
    else:
        for task in _bar(tasks, len(tasks), progress):
            _frame_task(task)
    meta = {
        "generator": "trip_exp.data.synthetic",  # its old name: the twin stays byte-identical
        "version": SYNTH_VERSION,
        "seed": spec.seed,
        "height": spec.height,
        "width": spec.width,
        "frames": list(spec.frames),
        "depth_unit_m": DEPTH_UNIT_M,
        "K": twin_camera(spec).tolist(),
    }
    (tmp / "twin.json").write_text(json.dumps(meta, indent=2) + "\n")
    if preview:
        write_previews(tmp)


def _bar(it, total: int, show: bool):
    return progress_bar(it, total=total, desc="rendering the twin", unit="frame", show=show)


def twin_folder(spec: TwinSpec, cache_dir: Path) -> Path:
    frames = "-".join(map(str, spec.frames))
    return (
        Path(cache_dir)
        / f"twin-v{SYNTH_VERSION}-seed{spec.seed}-{spec.height}x{spec.width}-{frames}"
    )


def cached_twin(spec: TwinSpec, cache_dir: Path, progress: bool = True) -> Path:
    """The twin for ``spec`` under ``cache_dir``, generated on first use. Its folder name holds
    every parameter, so a changed parameter gives a new data set, never a stale one."""
    from ...locking import file_lock

    out = twin_folder(spec, cache_dir)
    if (out / "twin.json").is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    # Jobs started at once need the same twin: one makes it, the others wait and read it (a
    # second maker would replace the folder under the first one's readers).
    with file_lock(out.with_name(f".{out.name}.lock")):
        if (out / "twin.json").is_file():
            return out
        return generate(spec, out, progress=progress, force=True)


_SCENE_CACHE: dict = {}


def _frame_task(task) -> None:
    spec, floor, index, tmp, with_hha = task
    key = (spec, floor)  # tasks come floor by floor: build each floor's scene once per process
    if key not in _SCENE_CACHE:
        _SCENE_CACHE.clear()
        _SCENE_CACHE[key] = floor_scene(spec, floor)
    scene = _SCENE_CACHE[key]
    colour, depth, labels, masks, kinds, _ = render_frame(spec, floor, index, scene)
    idx, stamp = frame_names(floor, index)
    seq_dir = Path(tmp) / SEQUENCES[floor]
    units = write_frame(seq_dir, idx, stamp, colour, depth, labels, masks, kinds)
    if not with_hha:
        return
    # HHA from the depth as it was written, so it equals the HHA of the depth PNG read back.
    outs = [
        (str(hha_file(seq_dir, name, idx, stamp)), limit)
        for name, limit in hha_folders(PAPER_FLOOR_LIMIT_M)
    ]
    write_images(depth_from_units(units, DEPTH_UNIT_M), twin_camera(spec), outs)


def twin_camera(spec: TwinSpec) -> np.ndarray:
    return kinect2_matrix(spec.height, spec.width)


def write_previews(root: Path, rows: int = 6) -> list[Path]:
    """One contact sheet per floor: colour, depth (metres, a colour bar; black where the
    sensor had no reading) and the labels over colour, each column titled, with a legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ..layout import discover, read_frame

    out_dir = Path(root) / "preview"
    out_dir.mkdir(exist_ok=True)
    written = []
    for seq in discover(root):
        picks = np.linspace(0, len(seq.frames) - 1, min(rows, len(seq.frames))).round().astype(int)
        h, w = read_frame(seq.frames[0], DEPTH_UNIT_M).shape
        height = 13 * len(picks) * h / (3 * w) + 1.0
        fig, axes = plt.subplots(
            len(picks), 3, figsize=(13, height), squeeze=False, layout="constrained"
        )
        cmap = plt.get_cmap("turbo").with_extremes(bad="black")
        for row, k in zip(axes, picks, strict=True):
            f = read_frame(seq.frames[k], DEPTH_UNIT_M)
            row[0].imshow(f.colour)
            row[0].set_ylabel(f"frame {f.files.index}", fontsize=8)
            lo, hi = KINECT_RANGE_M
            shown = row[1].imshow(np.ma.masked_equal(f.depth, 0), cmap=cmap, vmin=lo, vmax=hi)
            row[2].imshow(_label_picture(f))
            for ax in row:
                ax.set_xticks([])
                ax.set_yticks([])
        titles = ("colour", "depth (black: no reading)", "trip labels over colour")
        for ax, title in zip(axes[0], titles, strict=True):
            ax.set_title(title, fontsize=10)
        fig.colorbar(shown, ax=axes[:, 1].tolist(), shrink=0.6, label="depth (metres)")
        legend = [
            Patch(color=(1.0, 0.16, 0.16), label="trip hazard (binary_labels)"),
            Patch(facecolor="none", edgecolor=(1.0, 1.0, 0.0), label="one object (objects)"),
        ]
        fig.legend(handles=legend, loc="outside lower center", ncol=2, fontsize=9, frameon=False)
        fig.suptitle(f"{seq.name}: {len(seq.frames)} frames, {len(picks)} shown")
        path = out_dir / f"{seq.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def _label_picture(frame) -> np.ndarray:
    """Colour dimmed, trip pixels red, each object outlined in yellow and, when it is thin
    (a cable), boxed as well so that it does not vanish at preview size."""
    pic = (frame.colour * 0.5).astype(np.uint8)
    pic[frame.labels > 0] = (255, 40, 40)
    thickness = max(1, round(frame.shape[1] / 400))
    for mask in frame.objects:
        m = mask.astype(np.uint8)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(pic, contours, -1, (255, 255, 0), thickness)
        x, y, bw, bh = cv2.boundingRect(m)
        if min(bw, bh) <= 3 * thickness:
            corner, end = (x - 4, y - 4), (x + bw + 4, y + bh + 4)
            cv2.rectangle(pic, corner, end, (255, 255, 0), thickness)
    return pic
