"""Early fusion (Table I): colour and depth (4 channels) or HHA (6) stacked at the input of
one FCN-32s, its first layer's extra filters from the second modality's net."""

from __future__ import annotations

import torch

from trip_exp.models import FCN32s

from . import Approach


class EarlyFusion(FCN32s):
    """One FCN on colour concatenated with depth (4 channels) or HHA (6) at the input."""

    layer_roles = {"conv1_1": "first"}  # its learning-rate multiplier (training.loop)

    def __init__(self, channels: int, width: float = 1.0, dropout: float = 0.5):
        super().__init__(3 + channels, width, dropout, source="rgb")
        self.second_channels = channels

    def forward(self, colour: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        return super().forward(torch.cat([colour, other], dim=1))


def build(cfg):
    return EarlyFusion(int(cfg.modality.channels), float(cfg.model.width), float(cfg.model.dropout))


APPROACH = Approach(
    name="early",
    label="Early",
    text="Early fusion: colour and {stream} stacked at the input of one FCN-32s",
    build=build,
)
