"""TripNet (McMahon et al. 2015), the earlier prototype of Table II: an AlexNet classifier of
image regions, R-CNN style, whose region scores are painted back into a pixel map so the
same pixel metrics apply.

Assumed, since the prototype's paper is not in this repository: regions are squares of
`region` x the input height on a regular grid with `overlap` between neighbours, each
resized to `crop` pixels (227 as AlexNet); a pixel's scores are the mean of the scores of
the regions covering it. Training uses the FCNs' per-pixel loss on that painted map, which
weights each region by the pixels it covers (R-CNN would instead label each region by its
overlap with a hazard). The prototype started from ImageNet's AlexNet; the cpu profile's
stand-in is this net pretrained on the twin's rooms (`python -m trip_exp.pretraining
model=tripnet`), as the FCNs start from twin-pretrained nets in place of NYUDv2's.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from trip_exp.models.vgg_fcn import N_CLASSES, msra_, scaled

from . import Approach, PretrainedNet


def _even(channels: int, width: float) -> int:
    return max(2, 2 * round(channels * width / 2))  # grouped convs need even counts


class TripNet(nn.Module):
    layer_roles = {"fc8": "final"}  # its classifier takes the final layers' rate
    transplanted = ("conv1", "conv2", "conv3", "conv4", "conv5", "fc6", "fc7")  # not fc8

    def __init__(
        self,
        in_channels: int = 3,
        width: float = 1.0,
        dropout: float = 0.5,
        region: float = 0.25,
        overlap: float = 0.5,
        crop: int = 227,
        n_classes: int = N_CLASSES,
    ):
        super().__init__()
        if not 0 < region <= 1 or not 0 <= overlap < 1:
            raise ValueError("model.region must be in (0, 1] and model.overlap in [0, 1)")
        self.region, self.overlap, self.crop = region, overlap, crop
        c1, c2, c3, c5 = (_even(c, width) for c in (96, 256, 384, 256))
        fc = scaled(4096, width)
        self.conv1 = nn.Conv2d(in_channels, c1, 11, stride=4)
        self.norm1 = nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75)
        self.conv2 = nn.Conv2d(c1, c2, 5, padding=2, groups=2)
        self.norm2 = nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75)
        self.conv3 = nn.Conv2d(c2, c3, 3, padding=1)
        self.conv4 = nn.Conv2d(c3, c3, 3, padding=1, groups=2)
        self.conv5 = nn.Conv2d(c3, c5, 3, padding=1, groups=2)
        self.pool = nn.MaxPool2d(3, stride=2, ceil_mode=True)
        self.pool5 = nn.AdaptiveMaxPool2d(6)  # 6 x 6 at crop 227, also fits smaller crops
        self.fc6 = nn.Linear(c5 * 36, fc)
        self.fc7 = nn.Linear(fc, fc)
        self.fc8 = nn.Linear(fc, n_classes)
        self.drop = nn.Dropout(dropout)
        msra_(self)

    def classify(self, regions: torch.Tensor) -> torch.Tensor:
        """R x C x crop x crop regions -> R x 2 class scores."""
        h = self.pool(self.norm1(F.relu(self.conv1(regions))))
        h = self.pool(self.norm2(F.relu(self.conv2(h))))
        h = F.relu(self.conv4(F.relu(self.conv3(h))))
        h = self.pool5(self.pool(F.relu(self.conv5(h)))).flatten(1)
        h = self.drop(F.relu(self.fc6(h)))
        h = self.drop(F.relu(self.fc7(h)))
        return self.fc8(h)

    def grid(self, height: int, width: int) -> tuple[int, int, int, int]:
        """Region side, stride, and the padded size that the grid tiles exactly."""
        side = max(1, min(round(self.region * height), height, width))
        stride = max(1, round(side * (1 - self.overlap)))

        def padded(n):
            return side + stride * math.ceil((n - side) / stride)

        return side, stride, padded(height), padded(width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, c, h, w = x.shape
        fmt = layout(x)
        side, stride, hp, wp = self.grid(h, w)
        x = F.pad(x, (0, wp - w, 0, hp - h), mode="replicate")
        cols = F.unfold(x, side, stride=stride)  # N, C*side*side, L
        n_regions = cols.shape[-1]
        regions = cols.transpose(1, 2).reshape(n * n_regions, c, side, side)
        # In the input's layout (NHWC under train.channels_last): resized there, conv1 reads
        # them without converting them, which cost ~40 % of a step (the same numbers).
        regions = regions.contiguous(memory_format=fmt)
        regions = F.interpolate(regions, size=(self.crop, self.crop), mode="bilinear")
        classes = self.fc8.out_features
        scores = self.classify(regions).view(n, n_regions, classes).transpose(1, 2)
        painted = scores.unsqueeze(2).expand(n, classes, side * side, n_regions)
        total = F.fold(painted.reshape(n, -1, n_regions), (hp, wp), side, stride=stride)
        ones = torch.ones(1, side * side, n_regions, dtype=x.dtype, device=x.device)
        count = F.fold(ones, (hp, wp), side, stride=stride)
        return (total / count)[:, :, :h, :w]


def layout(x: torch.Tensor) -> torch.memory_format:
    nhwc = x.is_contiguous(memory_format=torch.channels_last) and not x.is_contiguous()
    return torch.channels_last if nhwc else torch.contiguous_format


def build(cfg, n_classes: int = N_CLASSES):
    m, channels = cfg.model, int(cfg.modality.channels)
    width, dropout = float(m.width), float(m.dropout)
    net = TripNet(channels, width, dropout, m.region, m.overlap, m.crop, n_classes)
    net.source = "tripnet"  # the `model.weights` key it starts from (`start_nets`)
    return net


APPROACH = Approach(
    name="tripnet",
    label="TripNet",
    text="TripNet (McMahon et al. 2015): AlexNet on colour regions",
    build=build,
    modalities=("rgb",),
    table="II",
    fixed={"fusion": "none", "modality": "rgb"},
    streams=1,
    paper_start="ImageNet's AlexNet (the prototype's)",
    pretrained=PretrainedNet(
        prefix="tripnet",
        modalities=("rgb",),
        model_keys=("name", "region", "overlap", "crop"),
        steps="tripnet",  # a region net costs ~20 FCN steps: the profile gives it fewer
        build=build,
        note="The twin-pretrained {modality} TripNet (AlexNet) of the {profile} profile: the "
        "CPU stand-in for the ImageNet AlexNet the prototype started from.",
    ),
)
