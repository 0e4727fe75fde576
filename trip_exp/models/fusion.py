"""The paper's four ways of fusing colour with depth or HHA (Section III-B, docs/facts.md §4).

Every net takes the streams as positional tensors, colour first, and returns N x 2 x H x W
class scores. Streams are attributes named after their modality (`rgb`, `d`, `hha`), each a
VGG16 FCN with Caffe layer names, so `rgb.conv1_1.weight` comes from the colour net.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .vgg_fcn import FC_CHANNELS, N_CLASSES, FCN32s, Upscore, dropout, head, msra_, scaled


class EarlyFusion(FCN32s):
    """One FCN on colour concatenated with depth (4 channels) or HHA (6) at the input."""

    def __init__(self, channels: int, width: float = 1.0, dropout: float = 0.5):
        super().__init__(3 + channels, width, dropout, source="rgb")
        self.second_channels = channels

    def forward(self, colour: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        return super().forward(torch.cat([colour, other], dim=1))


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


class MidFusion(TwoStream):
    """Two streams joined inside the net; the layers after the join are new ("shared").

    `at="pool5"` (the paper's text): pool5 activations concatenated, then new fc6, fc7, score.
    `at="fc6"` (the authors' code): each stream keeps its fc6, the two fc6 outputs are
    concatenated, then a new 1x1 conv (`fc7`) with dropout and the score.
    """

    shared_layers = ("fc6", "fc7", "score_fr")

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


def mixdcnn(scores: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """MixDCNN gating per pixel (Ge et al. 2016): C_k = max over classes of stream k's scores,
    alpha = softmax over streams of C_k, fused = sum_k alpha_k z_k. Gradients flow through the
    gate. Returns (fused N x C x H x W, gate K x N x H x W)."""
    z = torch.stack(scores)  # K, N, C, H, W
    gate = torch.softmax(z.amax(dim=2), dim=0)
    return (gate.unsqueeze(2) * z).sum(dim=0), gate


class LateProportional(TwoStream):
    """Two full FCNs trained jointly; their full-resolution score maps gated by MixDCNN."""

    def __init__(self, modality: str, channels: int, width=1.0, dropout=0.5):
        super().__init__(modality, channels, width, dropout)

    def forward(self, colour, other, return_gate: bool = False):
        fused, gate = mixdcnn(self.streams(colour, other))
        return (fused, gate) if return_gate else fused


def overlay(colour, other, depth_valid, combine: str = "probabilities"):
    """Late overlay on two single-modality predictions: where depth was recorded the two are
    added, elsewhere colour's prediction stands (the paper, Section III-B).

    Works on trip probabilities (numpy or torch, any shape, `depth_valid` boolean of the same
    shape). `combine="probabilities"` adds the two softmax outputs, i.e. their mean is the
    fused trip probability; `combine="scores"` adds the two nets' class scores before the
    softmax, computed here from the probabilities' log-odds (exact for two classes).
    """
    if combine == "probabilities":
        both = (colour + other) / 2
    elif combine == "scores":
        lib = torch if isinstance(colour, torch.Tensor) else np
        eps = 1e-7
        c, s = lib.clip(colour, eps, 1 - eps), lib.clip(other, eps, 1 - eps)
        logit = lib.log(c / (1 - c)) + lib.log(s / (1 - s))
        both = 1 / (1 + lib.exp(-logit))
    else:
        raise ValueError(f"fusion.combine must be probabilities or scores, not {combine!r}")
    lib = torch if isinstance(colour, torch.Tensor) else np
    return lib.where(depth_valid, both, colour)


class LateOverlay(TwoStream):
    """The two single-modality nets late overlay combines. They are trained separately (as the
    `fusion=none` runs); this module exists so the approach has a model to describe and run."""

    def __init__(
        self, modality: str, channels: int, width=1.0, dropout=0.5, combine="probabilities"
    ):
        super().__init__(modality, channels, width, dropout)
        self.combine = combine

    def forward(self, colour, other, depth_valid):
        p_colour, p_other = (torch.softmax(s, dim=1)[:, 1] for s in self.streams(colour, other))
        p = overlay(p_colour, p_other, depth_valid, self.combine)
        # Back to two class scores (log-probabilities), so every model's output looks alike.
        return torch.log(torch.stack([1 - p, p], dim=1).clamp_min(1e-12))
