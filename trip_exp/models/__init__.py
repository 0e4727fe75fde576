"""The networks of the paper's 11 approaches and of TripNet, built from a composed config."""

from __future__ import annotations

from omegaconf import DictConfig
from torch import nn

from .fusion import EarlyFusion, LateOverlay, LateProportional, MidFusion, mixdcnn, overlay
from .tripnet import TripNet
from .vgg_fcn import FCN32s
from .weights import WeightsError, initialise

__all__ = [
    "EarlyFusion",
    "FCN32s",
    "LateOverlay",
    "LateProportional",
    "MidFusion",
    "TripNet",
    "WeightsError",
    "build_model",
    "input_channels",
    "mixdcnn",
    "overlay",
]


def input_channels(cfg: DictConfig) -> list[int]:
    """Channels of each input stream: [modality] alone, or [3 (colour), modality]."""
    second = int(cfg.modality.channels)
    return [second] if cfg.fusion.name == "none" else [3, second]


def build_model(cfg: DictConfig) -> nn.Module:
    """The approach's network, initialised from `model.weights` or msra noise.

    Seed torch before calling: random initialisation draws from its generator.
    """
    m, fusion, modality = cfg.model, cfg.fusion, cfg.modality.name
    width, dropout = float(m.width), float(m.dropout)
    second = int(cfg.modality.channels)
    if m.name == "tripnet":
        if fusion.name != "none":
            raise ValueError("model=tripnet is a single-stream net: use it with fusion=none")
        return TripNet(second, width, dropout, m.region, m.overlap, m.crop)
    if fusion.name == "none":
        net = FCN32s(second, width, dropout, source="rgb" if modality == "rgb" else "hha")
    elif fusion.name == "early":
        net = EarlyFusion(second, width, dropout)
    elif fusion.name == "mid":
        net = MidFusion(modality, second, width, dropout, float(fusion.shared_dropout), fusion.at)
    elif fusion.name == "late_prop":
        net = LateProportional(modality, second, width, dropout)
    elif fusion.name == "late_overlay":
        net = LateOverlay(modality, second, width, dropout, fusion.combine)
    else:
        raise ValueError(f"unknown fusion {fusion.name!r}")
    initialise(net, m.weights, fusion.get("init"))
    return net
