"""The nets' building blocks: VGG16 FCN-32s with Caffe layer names and its fast path, the
two-stream base, and starting weights by layer name. Each approach's own net is in
`trip_exp.approaches`."""

from __future__ import annotations

from .vgg_fcn import FCN32s, place, set_fast_path
from .weights import WeightsError, initialise, initialise_whole, streams

__all__ = [
    "FCN32s",
    "WeightsError",
    "initialise",
    "initialise_whole",
    "place",
    "set_fast_path",
    "streams",
]
