"""FCN-32s features computed without most of conv1_1's 100-pixel zero margin, exactly.

FCN pads its input by 100 so that any size gives a full score map; at the cpu profile that
makes the first block's maps 4.5x the frame's area (333 x 438 for 135 x 240). Away from the
frame and from the map's own border every row of the margin is the same row, and every column
the same column: a convolution or pooling of identical rows gives identical rows. So before
each block the margin bands are cut down to the few rows the block needs and, where a band
would run out, copies of one of its rows are put back. Where the frame's reach meets the
border's (block 4 at the cpu profile), the full map is restored. Every value equals the full
computation's; only the float rounding of the summed gradients differs.
"""

from __future__ import annotations

from functools import lru_cache

import torch

PAD = 100  # conv1_1's zero padding (FCN-32s)

# A band of identical rows [start, stop) in one axis of a map, in that map's coordinates.
Band = tuple[int, int]


def _conv(band: Band, pad: int) -> Band:
    """Rows of a 3x3 convolution's output that see only band rows."""
    return band[0] + pad, band[1] + pad - 2


def _pool(band: Band, n: int) -> Band:
    """Rows of a 2x2 stride-2 ceil-mode pooling's output that see only band rows."""
    start = -(-band[0] // 2)
    stop = start
    while 2 * stop < n and min(2 * stop + 2, n) <= band[1]:
        stop += 1
    return start, stop


def _size(n: int, layer: tuple[str, int]) -> int:
    kind, pad = layer
    return n + 2 * pad - 2 if kind == "conv" else -(-(n - 2) // 2) + 1


def _out(band: Band, n: int, layer: tuple[str, int]) -> Band:
    return _conv(band, layer[1]) if layer[0] == "conv" else _pool(band, n)


def _length(band: Band) -> int:
    return band[1] - band[0]


@lru_cache(maxsize=64)
def axis_plan(size: int, segments: tuple[tuple[tuple[str, int], ...], ...]) -> tuple:
    """Along an axis of `size` frame pixels, for each run of layers in `segments` and once after
    the last: the two margin bands (top, bottom) of the map entering it and how many of their
    rows to cut (positive) or put back (negative). The first entry cuts the zero margin itself.
    Each segment gets the fewest band rows that leave every layer's output one band row on each
    side; a cut stays a multiple of 2 per pooling, so the windows keep their phase. Where the
    frame's reach meets the border's, the full map is restored and stays so."""
    n, bands, cut = size + 2 * PAD, [(0, PAD), (PAD + size, 2 * PAD + size)], [0, 0]
    plan, live = [], True
    for layers in segments:
        step = (0, 0)
        if live:
            top = _best_cut(bands[0], cut[0], n, layers)
            # the bottom band's position after the top's cut decides its pooling phase
            moved = _shrink(bands, (top - cut[0], 0)) if top is not None else bands
            bottom = _best_cut(moved[1], cut[1], n - (top or 0) + cut[0], layers)
            wanted = [top, bottom]
            if None in wanted:
                wanted, live = [0, 0], False
            step = (wanted[0] - cut[0], wanted[1] - cut[1])
            plan.append((tuple(bands), step))
            n, bands, cut = n - sum(step), _shrink(bands, step), wanted
        else:
            plan.append(((), step))
        for layer in layers:
            bands = [_out(b, n, layer) for b in bands] if live else bands
            n = _size(n, layer)
            if layer[0] == "pool":
                cut = [c // 2 for c in cut]
    restore = (-cut[0], -cut[1]) if live else (0, 0)
    plan.append((tuple(bands) if live else (), restore))
    return tuple(plan)


def _best_cut(band: Band, cut: int, n: int, layers) -> int | None:
    """The most rows this side may have cut before `layers`, or None if not even none works."""
    multiple = 2 ** sum(kind == "pool" for kind, _ in layers)
    best = None
    for wanted in range(0, cut + _length(band), multiple):
        shrunk, size, ok = (band[0], band[1] - (wanted - cut)), n - (wanted - cut), True
        for layer in layers:
            shrunk, size = _out(shrunk, size, layer), _size(size, layer)
            ok = ok and _length(shrunk) >= 1
        best = wanted if ok else best
    return best


def _shrink(bands: list[Band], step) -> list[Band]:
    """The bands after `step` (cuts from each band's start; the bottom band moves up)."""
    (a0, b0), (a1, b1) = bands
    top, bottom = step
    return [(a0, b0 - top), (a1 - top, b1 - top - bottom)]


def adjust(x: torch.Tensor, dim: int, bands, step, fmt=torch.contiguous_format) -> torch.Tensor:
    """Cut `step[s]` rows from the start of band s, or put back -step[s] copies of its first
    row, in one concatenation along `dim`. `fmt` is x's memory format: the copies are made in
    it, so the result keeps it (vmap cannot be asked for it)."""
    if step == (0, 0):
        return x
    pieces, at = [], 0
    for (start, _), delta in zip(bands, step, strict=True):
        pieces.append(x.narrow(dim, at, start - at))
        if delta < 0:
            row = x.narrow(dim, start, 1)
            copies = row.expand(*x.shape[:dim], -delta, *x.shape[dim + 1 :])
            pieces.append(copies.contiguous(memory_format=fmt))
        at = start + max(delta, 0)
    pieces.append(x.narrow(dim, at, x.shape[dim] - at))
    return torch.cat(pieces, dim)
