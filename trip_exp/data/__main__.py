"""Data set tools: ``inspect`` a data set in the real layout, ``synth`` the synthetic twin.

python -m trip_exp.data inspect ROOT [--json]
python -m trip_exp.data synth --out DIR [--seed N] [--height H] [--width W]
                              [--frames 30,32,40,16] [--preview] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from ..config import CONF_DIR, options
from ..errors import USER_EXIT, UserError
from ..progress import bar as progress_bar
from .hha import write_hha
from .layout import DataError, discover, iter_frames
from .twin import DEFAULT_FRAMES, DEPTH_UNIT_M, PAPER_FLOOR_LIMIT_M, TwinSpec, generate


def sequence_stats(root: Path, depth_unit_m: float, on_bad_frame: str) -> list[dict]:
    """Per sequence: frames, labelled objects, trip-pixel and missing-depth fractions, size."""
    sequences = discover(root)
    total = sum(len(s.frames) for s in sequences)
    stats = {
        s.name: {
            "name": s.name,
            "frames": 0,
            "objects": 0,
            "trip_pixels": 0,
            "missing": 0,
            "pixels": 0,
            "height": None,
            "width": None,
        }
        for s in sequences
    }
    frames = iter_frames(sequences, depth_unit_m, on_bad_frame=on_bad_frame)
    for frame in progress_bar(frames, total=total, desc="reading", unit="frame"):
        st = stats[frame.files.sequence]
        st["frames"] += 1
        st["objects"] += len(frame.objects)
        st["trip_pixels"] += int(frame.labels.sum())
        st["missing"] += int((frame.depth == 0).sum())
        st["pixels"] += frame.labels.size
        if st["height"] is None:
            st["height"], st["width"] = frame.shape
    out = []
    for st in stats.values():
        pixels = max(st.pop("pixels"), 1)
        st["trip_fraction"] = st.pop("trip_pixels") / pixels
        st["missing_depth_fraction"] = st.pop("missing") / pixels
        out.append(
            {
                k: st[k]
                for k in (
                    "name",
                    "frames",
                    "objects",
                    "trip_fraction",
                    "missing_depth_fraction",
                    "height",
                    "width",
                )
            }
        )
    return out


def _inspect(args) -> None:
    seqs = sequence_stats(Path(args.root), args.depth_unit, args.on_bad_frame)
    if args.json:
        print(json.dumps({"sequences": seqs}, indent=2))
        return
    print(f"{'sequence':<42} {'frames':>6} {'objects':>7} {'trip %':>7} {'no depth %':>10}  size")
    for s in seqs:
        print(
            f"{s['name']:<42} {s['frames']:>6} {s['objects']:>7} {100 * s['trip_fraction']:>7.2f}"
            f" {100 * s['missing_depth_fraction']:>10.2f}  {s['height']}x{s['width']}"
        )


def _frames(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--frames takes counts like 30,32,40,16, not {text!r}"
        ) from None


def _synth(args) -> None:
    default = TwinSpec()
    twin = {"height": default.height, "width": default.width, "frames": default.frames}
    if args.profile:
        path = CONF_DIR / "profile" / f"{args.profile}.yaml"
        if not path.is_file():
            raise DataError(
                f"no profile {args.profile!r}; choose from: {', '.join(options('profile'))}"
            )
        twin.update(OmegaConf.to_container(OmegaConf.load(path).profile.twin))
    given = {k: getattr(args, k) for k in twin if getattr(args, k) is not None}
    twin.update(given)
    try:
        spec = TwinSpec(args.seed, twin["height"], twin["width"], tuple(twin["frames"]))
    except ValueError as err:
        raise DataError(str(err)) from None
    start = time.perf_counter()
    try:
        out = generate(
            spec,
            Path(args.out),
            preview=args.preview,
            jobs=args.jobs,
            force=args.force,
            hha=not args.no_hha,
        )
    except FileExistsError as err:
        raise DataError(str(err)) from None
    took = time.perf_counter() - start
    print(f"wrote {sum(spec.frames)} frames at {spec.height}x{spec.width} to {out} in {took:.1f} s")
    if args.preview:
        print(f"contact sheets in {out / 'preview'}")


def _camera(text: str) -> np.ndarray:
    try:
        fx, fy, cx, cy = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--camera takes fx,fy,cx,cy, not {text!r}") from None
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def _hha(args) -> None:
    root = Path(args.root)
    K = args.camera
    twin = root / "twin.json"
    if K is None and twin.is_file():  # the twin knows its camera
        K = np.array(json.loads(twin.read_text())["K"])
    start = time.perf_counter()
    n = write_hha(root, K, args.floor_limit, args.depth_unit, args.jobs, args.out)
    folders = "HHA/ and HHA_2/" if args.floor_limit else "HHA/"
    print(
        f"encoded {n} frame(s) into {folders} in {time.perf_counter() - start:.1f} s "
        f"(frames already up to date were skipped)"
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.data",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    depth_unit = {"type": float, "default": DEPTH_UNIT_M}
    depth_help = "metres per depth PNG unit (default %(default)s)"
    p = sub.add_parser("inspect", help="summarise a data set in the real layout")
    p.add_argument("root")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--depth-unit", **depth_unit, help=depth_help)
    p.add_argument("--on-bad-frame", choices=["error", "skip"], default="error")
    p.set_defaults(run=_inspect)
    p = sub.add_parser("synth", help="write the synthetic twin in the real layout")
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--height", type=int, help=f"default {TwinSpec.height}, or the profile's")
    p.add_argument("--width", type=int, help=f"default {TwinSpec.width}, or the profile's")
    frames = ",".join(map(str, DEFAULT_FRAMES))
    p.add_argument("--frames", type=_frames, help=f"frames per floor (default {frames})")
    p.add_argument("--profile", help="take height, width and frames from conf/profile/NAME.yaml")
    p.add_argument("--preview", action="store_true", help="write a contact sheet per floor")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument("--no-hha", action="store_true", help="leave HHA to `hha` (as dvc.yaml does)")
    p.set_defaults(run=_synth)
    p = sub.add_parser("hha", help="write HHA/ (and HHA_2/ with --floor-limit) from depth")
    p.add_argument("root")
    limit = f"metres below the camera the floor may be at most (the paper: {PAPER_FLOOR_LIMIT_M})"
    p.add_argument("--floor-limit", type=float, default=None, help=limit)
    camera = "fx,fy,cx,cy (0-based pixels); default: the twin's, else Kinect 2's"
    p.add_argument("--camera", type=_camera, default=None, help=camera)
    p.add_argument("--depth-unit", **depth_unit, help=depth_help)
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    out = "write OUT/<sequence>/HHA*/ instead of inside ROOT (data.hha_root=OUT)"
    p.add_argument("--out", type=Path, default=None, help=out)
    p.set_defaults(run=_hha)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        args.run(args)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return USER_EXIT
    return 0


if __name__ == "__main__":
    sys.exit(main())
