"""Late overlay (Table I): the colour net's and the second net's test predictions, added where
depth was recorded, colour's elsewhere. It trains nothing: it combines the saved predictions
of the two matching `fusion=none` runs (running them first when missing)."""

from __future__ import annotations

import numpy as np
import torch

from trip_exp.models.two_stream import TwoStream

from . import Approach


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

    takes_depth_valid = True  # a third input: where depth was recorded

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


def build(cfg):
    m = cfg.model
    return LateOverlay(
        cfg.modality.name,
        int(cfg.modality.channels),
        float(m.width),
        float(m.dropout),
        cfg.fusion.combine,
    )


def sources(modality: str) -> dict[str, tuple[str, str]]:
    return {"rgb": ("none", "rgb"), "second": ("none", modality)}


def combine(cfg, predictions: dict[str, list], samples) -> list[np.ndarray]:
    pairs = zip(predictions["rgb"], predictions["second"], samples, strict=True)
    return [
        np.asarray(overlay(c, d, s.depth_valid, cfg.fusion.combine), np.float32)
        for c, d, s in pairs
    ]


APPROACH = Approach(
    name="late_overlay",
    label="Late Overl.",
    text="Late overlay: the colour net's and the {stream} net's predictions, {stream} where "
    "depth was recorded",
    build=build,
    sources=sources,
    combine=combine,
)
