"""Seconds per frame of trip_exp's HHA encoder, one process, at 480 x 640 (the golden NYU
frame) and 540 x 960 (the trip data set's size: the NYU frame resized).

Target (issue 3): at 540 x 960 at most 1/20 of the public Python port of Gupta's toolbox on
the same machine. That port cannot be fetched here (no network but package registries), so its
time is the figure quoted for this machine in docs/facts.md §6, about 5 s per 540 x 960 frame.

    python benchmarks/hha.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from trip_exp.data import hha

FIXTURE = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "nyu_hha"
PORT_SECONDS_540x960 = 5.0  # docs/facts.md §6: the public Python port on this machine kind
NYU_K = np.array(
    [
        [518.85790117450188, 0, 324.58244941119034],
        [0, 519.46961112127485, 252.73616633400465],
        [0, 0, 1],
    ]
)


def per_frame(depth, K, raw, repeat: int) -> float:
    hha.encode(depth, K, raw)  # warm caches and lazy imports
    start = time.perf_counter()
    for _ in range(repeat):
        hha.encode(depth, K, raw)
    return (time.perf_counter() - start) / repeat


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one process, one thread: the port's setting
    depth = cv2.imread(str(FIXTURE / "depth_filled.png"), cv2.IMREAD_UNCHANGED) / 10000.0
    raw = cv2.imread(str(FIXTURE / "depth_raw.png"), cv2.IMREAD_UNCHANGED) / 10000.0
    t_nyu = per_frame(depth, NYU_K, raw, args.repeat)
    big = cv2.resize(depth, (960, 540), interpolation=cv2.INTER_NEAREST)
    big_raw = cv2.resize(raw, (960, 540), interpolation=cv2.INTER_NEAREST)
    K = NYU_K * np.array([[1.5], [1.125], [1]])
    t_big = per_frame(big, K, big_raw, args.repeat)
    print(f"480 x 640: {t_nyu:.3f} s/frame")
    print(
        f"540 x 960: {t_big:.3f} s/frame   public port (quoted): {PORT_SECONDS_540x960:.1f} s"
        f"   speed-up {PORT_SECONDS_540x960 / t_big:.1f}x (target >= 20x)"
    )


if __name__ == "__main__":
    main()
