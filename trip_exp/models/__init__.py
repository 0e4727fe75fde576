"""The networks of the paper's 11 approaches and of TripNet, built from a composed config."""

from __future__ import annotations

from omegaconf import DictConfig
from torch import nn

from .fusion import EarlyFusion, LateOverlay, LateProportional, MidFusion, mixdcnn, overlay
from .tripnet import TripNet
from .vgg_fcn import FCN32s, place, set_fast_path
from .weights import WeightsError, initialise, streams

__all__ = [
    "EarlyFusion",
    "FCN32s",
    "LateOverlay",
    "LateProportional",
    "MidFusion",
    "TripNet",
    "WeightsError",
    "build_model",
    "start_weights",
    "input_channels",
    "mixdcnn",
    "overlay",
    "place",
    "set_fast_path",
]


def input_channels(cfg: DictConfig) -> list[int]:
    """Channels of each input stream: [modality] alone, or [3 (colour), modality]."""
    channels = int(cfg.modality.channels)
    return [channels] if cfg.fusion.name == "none" else [3, channels]


INITS = ("weights", "twin", "msra")


def start_weights(cfg: DictConfig) -> dict:
    """The checkpoint files the streams start from, by `model.init`: the files named in
    `model.weights` (weights), the profile's twin-pretrained nets, made on first use (twin),
    or none (msra)."""
    init = cfg.model.get("init", "weights")
    if cfg.model.name == "tripnet":  # AlexNet regions: no FCN checkpoint fits it
        return {}
    if init not in INITS:
        raise ValueError(f"model.init must be one of {', '.join(INITS)}, not {init!r}")
    files = {k: v for k, v in dict(cfg.model.get("weights") or {}).items() if v}
    if files and init != "weights":
        keys = ", ".join(f"model.weights.{k}" for k in files)
        raise ValueError(
            f"{keys} set, but model.init={init} does not read them: add model.init=weights"
        )
    if init == "msra":
        return {}
    if init == "twin":
        from ..pretrain import ensure

        return ensure(cfg)
    return dict(cfg.model.weights or {})


def build_model(cfg: DictConfig) -> nn.Module:
    """The approach's network, initialised as `model.init` says (see `start_weights`).

    Seed torch before calling: random initialisation draws from its generator.
    """
    m, fusion, modality = cfg.model, cfg.fusion, cfg.modality.name
    width, dropout = float(m.width), float(m.dropout)
    channels = int(cfg.modality.channels)
    if m.name == "tripnet":  # config.check_approach: always fusion=none modality=rgb
        return TripNet(channels, width, dropout, m.region, m.overlap, m.crop)
    if fusion.name == "none":
        net = FCN32s(channels, width, dropout, source="rgb" if modality == "rgb" else "hha")
    elif fusion.name == "early":
        net = EarlyFusion(channels, width, dropout)
    elif fusion.name == "mid":
        net = MidFusion(modality, channels, width, dropout, float(fusion.shared_dropout), fusion.at)
    elif fusion.name == "late_prop":
        net = LateProportional(modality, channels, width, dropout)
    elif fusion.name == "late_overlay":
        net = LateOverlay(modality, channels, width, dropout, fusion.combine)
    else:
        raise ValueError(f"unknown fusion {fusion.name!r}")
    if modality == "d":  # depth streams: from the HHA net (the authors' code) or a depth net
        depth_from = m.get("depth_from", "hha")
        if depth_from not in ("hha", "d"):
            raise ValueError(f"model.depth_from must be hha or d, not {depth_from!r}")
        for _, stream in streams(net):
            if stream.conv1_1.in_channels == 1:
                stream.source = depth_from
        net.second_source = depth_from
    set_fast_path(net, bool(cfg.train.fast_path))
    initialise(net, start_weights(cfg), fusion.get("init"))
    return net
