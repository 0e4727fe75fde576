"""Start the streams from local NYUDv2 FCN-32s checkpoints (docs/facts.md §4), or from msra noise.

A checkpoint is a PyTorch state dict with Caffe layer names (`conv1_1.weight`, `fc6.bias`)
or a Caffe `.caffemodel`, whose protobuf wire format is decoded here (no Caffe needed).
Colour streams come from `model.weights.rgb`, HHA streams from `model.weights.hha`, depth
streams from `model.weights.hha` too (the authors' code) or, with `model.depth_from=d`, from a
depth net in `model.weights.d`;
the 40-class score layer is never copied, so score layers (and mid fusion's shared layers)
start fresh. Nothing is downloaded.

    python -m trip_exp.models.weights convert IN.caffemodel OUT.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..config.schema import Weights
from ..errors import UserError
from .vgg_fcn import CONV_LAYERS, FCN32s

log = logging.getLogger(__name__)
TRANSPLANTED = (*CONV_LAYERS, "fc6", "fc7")
EARLY_INIT = ("paper", "code", "caffe_mean")
SOURCES = tuple(f.name for f in dataclasses.fields(Weights))  # the `model.weights` keys
_said: set[str] = set()  # what `initialise` logged already in this process


class WeightsError(UserError, ValueError):
    """A missing, unreadable or mismatched checkpoint; names the config key and layers."""


# --- Caffe's protobuf wire format ------------------------------------------------------------
# NetParameter: 100 = layer (LayerParameter: 1 name, 7 blobs); 2 = layers (V1LayerParameter:
# 4 name, 6 blobs). BlobProto: 7 shape (BlobShape: 1 dim), 5 data (float), 8 double_data,
# 1-4 num/channels/height/width (legacy shape).


def _varint(buf: memoryview, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if pos >= len(buf):
            raise IndexError("varint runs past the end")
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7


def _fields(buf: memoryview, start: int, end: int):
    """(field number, wire type, value) of one message; length-delimited values are slices."""
    pos = start
    while pos < end:
        key, pos = _varint(buf, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 1:
            value, pos = buf[pos : pos + 8], pos + 8
        elif wire == 2:
            n, pos = _varint(buf, pos)
            value, pos = buf[pos : pos + n], pos + n
        elif wire == 5:
            value, pos = buf[pos : pos + 4], pos + 4
        else:
            raise IndexError(f"wire type {wire} at byte {pos}")
        if pos > end:
            raise IndexError("a field runs past the end of its message")
        yield field, wire, value


def _ints(wire: int, value) -> list[int]:
    if wire == 0:
        return [value]
    out, pos = [], 0  # packed
    while pos < len(value):
        v, pos = _varint(value, pos)
        out.append(v)
    return out


def _blob(buf: memoryview) -> np.ndarray:
    shape, legacy, chunks = [], {}, []
    for field, wire, value in _fields(buf, 0, len(buf)):
        if field == 7:
            for f, w, v in _fields(value, 0, len(value)):
                if f == 1:
                    shape += _ints(w, v)
        elif field in (1, 2, 3, 4) and wire == 0:
            legacy[field] = value
        elif field == 5:
            chunks.append(np.frombuffer(value, dtype="<f4"))
        elif field == 8:
            chunks.append(np.frombuffer(value, dtype="<f8").astype(np.float32))
    data = np.concatenate(chunks) if chunks else np.zeros(0, np.float32)
    if not shape:
        shape = [legacy.get(f, 1) for f in (1, 2, 3, 4)] if legacy else [data.size]
    if int(np.prod(shape)) != data.size:
        raise IndexError(f"blob of shape {shape} holds {data.size} values")
    return data.reshape(shape).astype(np.float32)


def read_caffemodel(path: str | Path) -> dict[str, list[np.ndarray]]:
    """Layer name -> its blobs (weights, then bias) from a binary `.caffemodel`."""
    path = Path(path)
    buf = memoryview(path.read_bytes())
    layers: dict[str, list[np.ndarray]] = {}
    try:
        for field, wire, value in _fields(buf, 0, len(buf)):
            if wire != 2 or field not in (100, 2):
                continue
            name_field, blob_field = (1, 7) if field == 100 else (4, 6)
            name, blobs = None, []
            for f, w, v in _fields(value, 0, len(value)):
                if f == name_field and w == 2:
                    name = bytes(v).decode("utf-8")
                elif f == blob_field and w == 2:
                    blobs.append(_blob(v))
            if name is not None and blobs:
                layers[name] = blobs
    except (IndexError, UnicodeDecodeError) as err:
        raise WeightsError(f"{path}: not a readable Caffe model ({err})") from None
    if not layers:
        raise WeightsError(f"{path}: no layers with weights; is it a .caffemodel?")
    return layers


def caffe_state_dict(layers: dict[str, list[np.ndarray]]) -> dict[str, torch.Tensor]:
    state = {}
    for name, blobs in layers.items():
        for suffix, blob in zip(("weight", "bias"), blobs, strict=False):
            if suffix == "bias":  # legacy blobs store a bias as 1 x 1 x 1 x N
                blob = blob.reshape(-1)
            state[f"{name}.{suffix}"] = torch.from_numpy(blob.copy())
    return state


def load_checkpoint(path: str | Path, key: str = "checkpoint") -> dict[str, torch.Tensor]:
    """A state dict with Caffe layer names from a `.caffemodel` or a `.pt`/`.pth` file."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise WeightsError(f"{key}: no such file {path}")
    if path.suffix == ".caffemodel":
        return caffe_state_dict(read_caffemodel(path))
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for a bad file
        raise WeightsError(f"{key}: {path} is not a PyTorch state dict ({err})") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise WeightsError(f"{key}: {path} does not hold a state dict of tensors")
    return state


def convert(src: str | Path, dst: str | Path) -> dict[str, torch.Tensor]:
    state = caffe_state_dict(read_caffemodel(src))
    torch.save(state, dst)
    return state


# --- transplanting -----------------------------------------------------------------------------


def streams(model: nn.Module) -> list[tuple[str, FCN32s]]:
    """Every VGG stream in the model with its module prefix ("" for a single net)."""
    return [(name, m) for name, m in model.named_modules() if isinstance(m, FCN32s)]


def _first_layer(model: nn.Module, colour: dict, hha: dict | None, mode: str):
    """conv1_1 of early fusion: 3 colour channels then the depth (1) or HHA (3) channels.

    paper: "initialised from both the colour and HHA pre-trained networks": colour filters
      from the colour net, the extra filters from the HHA net; the bias, belonging to both,
      is their mean (our reading).
    code: only the extra filters come from the HHA net; the bias is the colour net's.
    caffe_mean: Caffe FCN's RGB-D net: each extra channel gets the mean of the colour filters.
    For one depth channel, HHA-net filters are averaged over their three input channels.
    """
    w_rgb, b_rgb = colour["conv1_1.weight"], colour["conv1_1.bias"]
    extra = model.second_channels
    key = f"model.weights.{getattr(model, 'second_source', 'hha')}"
    if mode == "caffe_mean":
        w_extra = w_rgb.mean(dim=1, keepdim=True).expand(-1, extra, -1, -1)
        bias = b_rgb
    else:
        if hha is None:
            raise WeightsError(
                f"fusion.init={mode} takes the extra first-layer filters from {key}: "
                f"set {key}, or use fusion.init=caffe_mean"
            )
        w_extra = _adapt_first(hha["conv1_1.weight"], extra)
        bias = (b_rgb + hha["conv1_1.bias"]) / 2 if mode == "paper" else b_rgb
    return torch.cat([w_rgb, w_extra], dim=1), bias


def _adapt_first(weight: torch.Tensor, in_channels: int) -> torch.Tensor:
    if weight.shape[1] == 3 and in_channels == 1:  # depth from the HHA net
        return weight.mean(dim=1, keepdim=True)
    return weight


def initialise(model: nn.Module, weights, early_init: str | None = None) -> list[str]:
    """Copy pre-trained layers into every stream; returns what was done, for the log."""
    files = {k: v for k, v in dict(weights or {}).items() if v}
    unknown = set(files) - set(SOURCES)
    if unknown:
        known = ", ".join(SOURCES)
        raise WeightsError(f"model.weights has keys {sorted(unknown)}; known: {known}")
    if not files:
        return say(["model.weights: no checkpoint configured, random initialisation (msra)"])
    loaded = {k: load_checkpoint(p, f"model.weights.{k}") for k, p in files.items()}
    done = []
    for prefix, stream in streams(model):
        source = loaded.get(stream.source)
        where = prefix or "net"
        if source is None:
            done.append(f"{where}: model.weights.{stream.source} not set, msra")
            continue
        key = f"model.weights.{stream.source}"
        new = {}
        for layer in TRANSPLANTED:
            if not hasattr(stream, layer):
                continue
            for part in ("weight", "bias"):
                name = f"{layer}.{part}"
                if name not in source:
                    raise WeightsError(f"{key} ({files[stream.source]}) has no layer {name}")
                new[name] = source[name]
        first = new["conv1_1.weight"]
        if getattr(stream, "second_channels", 0):  # early fusion: colour + second stacked
            if early_init not in EARLY_INIT:
                raise WeightsError(f"fusion.init must be one of {EARLY_INIT}, not {early_init!r}")
            second = loaded.get(getattr(stream, "second_source", "hha"))
            new["conv1_1.weight"], new["conv1_1.bias"] = _first_layer(
                stream, source, second, early_init
            )
        else:
            new["conv1_1.weight"] = _adapt_first(first, stream.conv1_1.in_channels)
        own = stream.state_dict()
        bad = [
            f"{n} {tuple(v.shape)} in the file, {tuple(own[n].shape)} in the model"
            for n, v in new.items()
            if v.shape != own[n].shape
        ]
        if bad:
            raise WeightsError(
                f"{key} ({files[stream.source]}) does not fit the {where} stream: "
                + "; ".join(bad[:4])
                + (f"; and {len(bad) - 4} more" if len(bad) > 4 else "")
                + " (pre-trained VGG16 weights need model.width=1)"
            )
        stream.load_state_dict(new, strict=False)
        done.append(f"{where}: {len(new) // 2} layers from {files[stream.source]}")
    return say(done)


def say(lines: list[str]) -> list[str]:
    """Log where the net's layers came from, each line once per process (not per fold)."""
    for line in lines:
        if line not in _said:
            log.info(line)
            _said.add(line)
    return lines


def initialise_whole(model: nn.Module, weights) -> list[str]:
    """A net with no FCN-32s stream (TripNet): every layer it names `transplanted` from the
    checkpoint named by its `source` key (`model.weights.tripnet`), the class scores fresh;
    msra when none is set."""
    key = f"model.weights.{model.source}"
    path = dict(weights or {}).get(model.source)
    if not path:
        return say([f"net: {key} not set, msra"])
    source = load_checkpoint(path, key)
    own = model.state_dict()
    names = [f"{layer}.{part}" for layer in model.transplanted for part in ("weight", "bias")]
    missing = [n for n in names if n not in source]
    if missing:
        kind = type(model).__name__
        raise WeightsError(f"{key} ({path}) has no layer {missing[0]}: not a {kind} checkpoint")
    bad = [n for n in names if source[n].shape != own[n].shape]
    if bad:
        n = bad[0]
        raise WeightsError(
            f"{key} ({path}) does not fit the net: {n} {tuple(source[n].shape)} in the file, "
            f"{tuple(own[n].shape)} in the model (pretrained at another model.width?)"
        )
    model.load_state_dict({n: source[n] for n in names}, strict=False)
    return say([f"net: {len(names) // 2} layers from {path}"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trip_exp.models.weights")
    sub = parser.add_subparsers(dest="command", required=True)
    conv = sub.add_parser("convert", help="a .caffemodel to a PyTorch state dict")
    conv.add_argument("src", type=Path)
    conv.add_argument("dst", type=Path)
    args = parser.parse_args(argv)
    try:
        state = convert(args.src, args.dst)
    except (WeightsError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    n = sum(v.numel() for v in state.values())
    print(f"{args.dst}: {len(state)} tensors, {n:,} values")
    return 0


if __name__ == "__main__":
    sys.exit(main())
