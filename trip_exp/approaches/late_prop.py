"""Late proportional fusion (Table I, MixDCNN): two full FCNs trained jointly, their score
maps gated per pixel by their confidence."""

from __future__ import annotations

import torch

from trip_exp.models.two_stream import TwoStream

from . import Approach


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


def build(cfg):
    m = cfg.model
    return LateProportional(
        cfg.modality.name, int(cfg.modality.channels), float(m.width), float(m.dropout)
    )


APPROACH = Approach(
    name="late_prop",
    label="Late Prop.",
    text="Late proportional fusion (MixDCNN): a colour and a {stream} stream gated per pixel "
    "by their confidence",
    build=build,
)
