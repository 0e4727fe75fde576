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


def adjust(x: torch.Tensor, rows, cols, fmt=torch.contiguous_format) -> torch.Tensor:
    """x (N x C x H x W) with its margin bands adjusted along H by `rows` and along W by
    `cols`, each an `axis_plan` entry (bands, step): cut step[s] rows from the start of band
    s, or put back -step[s] copies of its first row. `fmt` is x's memory format: the result
    and its gradient keep it (vmap cannot be asked for it)."""
    if rows[1] == cols[1] == (0, 0):
        return x
    return _Adjust.apply(x, rows, cols, fmt)


@lru_cache(maxsize=256)
def _runs(n: int, bands, step) -> tuple:
    """The adjusted axis as (source row, count, copies) runs: `count` rows from the source
    row on, or (copies) `count` copies of the source row."""
    runs, at = [], 0
    for (start, _), delta in zip(bands, step, strict=True):
        runs.append((at, start - at, False))
        if delta < 0:
            runs.append((start, -delta, True))
        at = start + max(delta, 0)
    runs.append((at, n - at, False))
    return tuple(run for run in runs if run[1])


def _along(x: torch.Tensor, dim: int, plan, fmt) -> torch.Tensor:
    bands, step = plan
    if step == (0, 0):
        return x
    pieces = []
    for start, count, copies in _runs(x.shape[dim], bands, step):
        if copies:
            shape = (*x.shape[:dim], count, *x.shape[dim + 1 :])
            pieces.append(x.narrow(dim, start, 1).expand(shape).contiguous(memory_format=fmt))
        else:
            pieces.append(x.narrow(dim, start, count))
    return torch.cat(pieces, dim)


def _along_backward(grad: torch.Tensor, shape, dim: int, plan, fmt) -> torch.Tensor:
    """The gradient of `_along` for an input of `shape`: kept rows take theirs, a copied row
    the sum of its copies', a cut row zero; made in one buffer of `fmt`."""
    bands, step = plan
    if step == (0, 0):
        return grad
    out = grad.new_empty_strided(shape, _strides(shape, fmt))
    for (start, _), delta in zip(bands, step, strict=True):
        if delta > 0:
            out.narrow(dim, start, delta).zero_()
    at, sums = 0, []
    for start, count, copies in _runs(shape[dim], bands, step):
        piece = grad.narrow(dim, at, count)
        if copies:
            sums.append((start, piece.sum(dim, keepdim=True)))
        else:
            out.narrow(dim, start, count).copy_(piece)
        at += count
    for start, total in sums:  # after the copies: the source row is also a kept row
        out.narrow(dim, start, 1).add_(total)
    return out


def _strides(shape, fmt) -> tuple[int, ...]:
    n, c, h, w = shape
    return (c * h * w, 1, w * c, c) if fmt == torch.channels_last else (c * h * w, h * w, w, 1)


class _Adjust(torch.autograd.Function):
    """`adjust` with its own gradient: the concatenation's would be one full-size NCHW zero
    tensor per piece, summed, and then copied into channels-last by the pooling before."""

    generate_vmap_rule = True

    @staticmethod
    def forward(x, rows, cols, fmt):
        return _along(_along(x, 2, rows, fmt), 3, cols, fmt)

    @staticmethod
    def setup_context(ctx, inputs, output):
        x, rows, cols, fmt = inputs
        ctx.plans = (tuple(x.shape), rows, cols, fmt)

    @staticmethod
    def backward(ctx, grad):
        shape, rows, cols, fmt = ctx.plans
        n, c, h, w = shape
        middle = (n, c, grad.shape[2], w)  # after the rows' adjustment, before the columns'
        grad = _along_backward(grad, middle, 3, cols, fmt)
        return _along_backward(grad, shape, 2, rows, fmt), None, None, None
