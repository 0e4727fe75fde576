"""Mid fusion (Table I): a colour and a second stream joined inside the net."""

from __future__ import annotations

import torch
from torch import nn

from trip_exp.models.two_stream import TwoStream
from trip_exp.models.vgg_fcn import FC_CHANNELS, N_CLASSES, Upscore, dropout, head, msra_, scaled

from . import Approach


class MidFusion(TwoStream):
    """Two streams joined inside the net; the layers after the join are new ("shared").

    `at="pool5"` (the paper's text): pool5 activations concatenated, then new fc6, fc7, score.
    `at="fc6"` (the authors' code): each stream keeps its fc6, the two fc6 outputs are
    concatenated, then a new 1x1 conv (`fc7`) with dropout and the score.
    """

    shared_layers = ("fc6", "fc7", "score_fr")
    # The learning-rate multiplier of its own layers (training.loop.layer_role).
    layer_roles = {"fc6": "shared", "fc7": "shared"}

    def __init__(
        self,
        modality: str,
        channels: int,
        width: float = 1.0,
        dropout: float = 0.5,
        shared_dropout: float = 0.5,
        at: str = "pool5",
    ):
        if at not in ("pool5", "fc6"):
            raise ValueError(f"fusion.at must be pool5 or fc6, not {at!r}")
        super().__init__(modality, channels, width, dropout, upto=at)
        self.at = at
        self.fast_path = True
        joined = 2 * self.rgb.out_channels
        fc = scaled(FC_CHANNELS, width)
        if at == "pool5":
            self.fc6 = nn.Conv2d(joined, fc, 7)
            self.relu6 = nn.ReLU(inplace=True)
            self.drop6 = nn.Dropout(shared_dropout)
            joined = fc
        self.fc7 = nn.Conv2d(joined, fc, 1)
        self.relu7 = nn.ReLU(inplace=True)
        self.drop7 = nn.Dropout(shared_dropout)
        self.score_fr = nn.Conv2d(fc, N_CLASSES, 1)
        self.upscore = Upscore()
        for layer in (self.fc7, self.score_fr, getattr(self, "fc6", None)):
            if layer is not None:
                msra_(layer)

    def forward(self, colour: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        size = colour.shape[-2:]
        h = torch.cat(self.streams(colour, other), dim=1)
        if self.at == "pool5":
            h = dropout(self.drop6, self.relu6(head(self, self.fc6, h)))
        h = dropout(self.drop7, self.relu7(head(self, self.fc7, h)))
        return self.upscore(head(self, self.score_fr, h), size)


def build(cfg):
    m, fusion = cfg.model, cfg.fusion
    return MidFusion(
        cfg.modality.name,
        int(cfg.modality.channels),
        float(m.width),
        float(m.dropout),
        float(fusion.shared_dropout),
        fusion.at,
    )


APPROACH = Approach(
    name="mid",
    label="Mid",
    text="Mid fusion: a colour and a {stream} stream joined at {cfg.fusion.at}, then shared layers",
    build=build,
)
