"""Two-stream nets: a colour FCN `rgb` and a second FCN named after its modality."""

from __future__ import annotations

import torch
from torch import nn

from .vgg_fcn import FCN32s


class TwoStream(nn.Module):
    """A colour stream `rgb` and a second stream named after its modality (`d` or `hha`), in
    that order (the order their layers draw their initial weights)."""

    def __init__(self, modality: str, channels: int, width: float, dropout: float, **stream):
        super().__init__()
        self.modality = modality
        self.rgb = FCN32s(3, width, dropout, source="rgb", **stream)
        self.add_module(modality, FCN32s(channels, width, dropout, source="hha", **stream))

    def streams(self, colour: torch.Tensor, other: torch.Tensor) -> list[torch.Tensor]:
        """Each stream's output on its input."""
        return [self.rgb(colour), getattr(self, self.modality)(other)]
