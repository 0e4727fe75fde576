"""Arithmetic whose last bits do not depend on the CPU, for everything that becomes a pixel.

numpy and OpenCV pick SIMD kernels by the instruction set at run time, and some of those
kernels round differently: numpy's AVX-512 `arctan2`, `power` and `exp` differ from its AVX2
ones by an ulp (numpy issue #23523), OpenCV's float filters differ with and without FMA, and
BLAS picks a kernel per CPU for `@`. One ulp before a cast to uint8 or a `floor` moves a pixel,
so the twin would render other bytes on another machine. Here every such step is made of
elementwise `+ - * /` and `sqrt` (correctly rounded, the same on every IEEE-754 CPU), Python's
scalar `math` functions, or integers. tests/test_twin_bytes.py renders a twin with the SIMD
dispatch restricted and requires the same bytes.
"""

from __future__ import annotations

import math

import numpy as np

_atan2 = np.frompyfunc(math.atan2, 2, 1)
_sin = np.frompyfunc(math.sin, 1, 1)


def rotate(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v @ m`` for 3-vectors in the last axis, as a fixed sum of products (no BLAS)."""
    m = np.asarray(m, v.dtype)
    return v[..., 0:1] * m[0] + v[..., 1:2] * m[1] + v[..., 2:3] * m[2]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product of the 3-vectors in the last axis, summed in a fixed order."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Element-wise ``arctan2`` by the C library's scalar function, not a SIMD kernel."""
    return _atan2(np.asarray(y, np.float64), np.asarray(x, np.float64)).astype(np.float64)


def sin(x: np.ndarray) -> np.ndarray:
    """Element-wise sine by the C library's scalar function, not a SIMD kernel."""
    return _sin(np.asarray(x, np.float64)).astype(np.float64)


def power_40(x: np.ndarray) -> np.ndarray:
    """``x ** 40`` by repeated multiplication (a fixed sequence of roundings)."""
    x8 = x * x
    x8 = x8 * x8
    x8 = x8 * x8
    x32 = x8 * x8
    x32 = x32 * x32
    return x32 * x8


def _cubic_weights(t: np.ndarray) -> np.ndarray:
    """OpenCV's bicubic weights (a = -0.75) for the four taps around fractional offset t."""
    a = -0.75
    d = np.stack([1 + t, t, 1 - t, 2 - t])
    near = ((a + 2) * d - (a + 3)) * d * d + 1
    far = ((a * d - 5 * a) * d + 8 * a) * d - 4 * a
    return np.where(d <= 1, near, far)


def _resize_axis(img: np.ndarray, size: int, axis: int) -> np.ndarray:
    n = img.shape[axis]
    src = (np.arange(size) + 0.5) * (n / size) - 0.5
    base = np.floor(src).astype(np.int64)
    w = _cubic_weights(src - base)
    out = np.zeros(img.shape[:axis] + (size,) + img.shape[axis + 1 :], np.float64)
    shape = [1] * img.ndim
    shape[axis] = size
    for k in range(4):
        taps = np.take(img, np.clip(base - 1 + k, 0, n - 1), axis=axis)
        out = out + taps * w[k].reshape(shape)
    return out


def resize_cubic(img: np.ndarray, height: int, width: int) -> np.ndarray:
    """Bicubic resampling of a 2-D float array (cv2.INTER_CUBIC's sampling, replicated border)."""
    return _resize_axis(_resize_axis(img.astype(np.float64), height, 0), width, 1)


def _convolve_axis(a: np.ndarray, weights, axis: int) -> np.ndarray:
    """`a` filtered along `axis` by `weights` (odd length), reflect-101 border as OpenCV's;
    the products summed in a fixed order, in `a`'s dtype (exact for integers)."""
    r = len(weights) // 2
    padded = np.pad(a, [(r, r) if k == axis else (0, 0) for k in range(a.ndim)], "reflect")
    n = a.shape[axis]
    out = np.zeros_like(a)
    for k, weight in enumerate(weights):
        out = out + weight * np.take(padded, np.arange(k, k + n), axis=axis)
    return out


def gaussian_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur of a 2-D array in float64."""
    radius = max(1, round(4 * sigma))
    kernel = np.array(
        [math.exp(-(v * v) / (2 * sigma * sigma)) for v in range(-radius, radius + 1)]
    )
    kernel = kernel / math.fsum(kernel)
    out = img.astype(np.float64)
    for axis in (0, 1):
        out = _convolve_axis(out, kernel, axis)
    return out


_GAMMA_LEVELS = 65535
# Linear level -> gamma-encoded level (sRGB-like 1/2.2), both on 16 bits, from scalar math.pow.
_GAMMA_LUT = np.array(
    [round(math.pow(i / _GAMMA_LEVELS, 1 / 2.2) * _GAMMA_LEVELS) for i in range(_GAMMA_LEVELS + 1)],
    np.int64,
)


def encode_8bit(linear: np.ndarray) -> np.ndarray:
    """Linear RGB in [0, 1] -> gamma 1/2.2 -> a 3 x 3 blur ([1, 4, 1] / 6 per axis, the
    Gaussian of sigma 0.6 to three digits) -> uint8, all after one rounding in integers."""
    level = np.round(np.clip(linear, 0, 1) * _GAMMA_LEVELS).astype(np.int64)
    g = _GAMMA_LUT[level]
    for axis in (0, 1):
        g = _convolve_axis(g, (1, 4, 1), axis)
    blurred = (g + 18) // 36
    return ((blurred * 255 + _GAMMA_LEVELS // 2) // _GAMMA_LEVELS).astype(np.uint8)
