"""VGG16 FCN-32s (Long et al.) as the paper's nets use it, with Caffe's layer names.

`conv1_1` is padded by 100, pools use ceil mode, fc6/fc7 are 7x7 and 1x1 convolutions, the
2-class `score_fr` is upsampled by a frozen bilinear transposed conv (`upscore`, kernel 64,
stride 32) and cropped at offset 19, so any input size gives a 2 x H x W score map. `width`
scales every hidden channel count (1.0 = the paper's 134M parameters).
"""

from __future__ import annotations

import torch
from torch import nn

# (block, convolutions, channels) of VGG16.
VGG16_BLOCKS = ((1, 2, 64), (2, 2, 128), (3, 3, 256), (4, 3, 512), (5, 3, 512))
FC_CHANNELS = 4096
CROP_OFFSET = 19
N_CLASSES = 2
CONV_LAYERS = tuple(f"conv{b}_{i}" for b, n, _ in VGG16_BLOCKS for i in range(1, n + 1))


def scaled(channels: int, width: float) -> int:
    return max(1, round(channels * width))


def msra_(module: nn.Module) -> None:
    """Caffe's `msra` filler (He et al., fan-in) with zero biases, on every conv below."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d | nn.Linear):
            nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def bilinear_kernel(channels: int, size: int) -> torch.Tensor:
    """The FCN `surgery.interp` kernel: bilinear per class, nothing across classes."""
    factor = (size + 1) // 2
    center = factor - 1 if size % 2 == 1 else factor - 0.5
    og = torch.arange(size, dtype=torch.float64)
    filt1d = 1 - (og - center).abs() / factor
    weight = torch.zeros(channels, channels, size, size, dtype=torch.float64)
    weight[range(channels), range(channels)] = torch.outer(filt1d, filt1d)
    return weight.float()


class Upscore(nn.ConvTranspose2d):
    """Fixed bilinear x32 upsampling then the crop back to the input size; never trained."""

    def __init__(self, n_classes: int = N_CLASSES):
        super().__init__(n_classes, n_classes, kernel_size=64, stride=32, bias=False)
        with torch.no_grad():
            self.weight.copy_(bilinear_kernel(n_classes, 64))
        self.weight.requires_grad_(False)

    def forward(self, score: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        up = super().forward(score)
        h, w = size
        return up[:, :, CROP_OFFSET : CROP_OFFSET + h, CROP_OFFSET : CROP_OFFSET + w]


class FCN32s(nn.Module):
    """One stream. `upto` truncates it for mid fusion: "pool5", "fc6" or "score" (whole net).
    `n_classes` is 2 (trip, other) except for pretraining's indoor classes.

    Attributes are named as in the Caffe prototxt (`conv1_1` ... `fc7`, `score_fr`, `upscore`),
    so a state dict with Caffe layer names loads into it.
    """

    def __init__(
        self,
        in_channels: int,
        width: float = 1.0,
        dropout: float = 0.5,
        upto: str = "score",
        source: str = "rgb",
        n_classes: int = N_CLASSES,
    ):
        super().__init__()
        if upto not in ("pool5", "fc6", "score"):
            raise ValueError(f"upto must be pool5, fc6 or score, not {upto!r}")
        self.upto = upto
        self.source = source  # the pre-trained NYUDv2 net this stream starts from: rgb or hha
        c_in = in_channels
        for block, n, channels in VGG16_BLOCKS:
            c = scaled(channels, width)
            for i in range(1, n + 1):
                pad = 100 if (block, i) == (1, 1) else 1
                self.add_module(f"conv{block}_{i}", nn.Conv2d(c_in, c, 3, padding=pad))
                self.add_module(f"relu{block}_{i}", nn.ReLU(inplace=True))
                c_in = c
            self.add_module(f"pool{block}", nn.MaxPool2d(2, stride=2, ceil_mode=True))
        self.out_channels = c_in
        fc = scaled(FC_CHANNELS, width)
        if upto in ("fc6", "score"):
            self.fc6 = nn.Conv2d(c_in, fc, 7)
            self.relu6 = nn.ReLU(inplace=True)
            self.drop6 = nn.Dropout(dropout)
            self.out_channels = fc
        if upto == "score":
            self.fc7 = nn.Conv2d(fc, fc, 1)
            self.relu7 = nn.ReLU(inplace=True)
            self.drop7 = nn.Dropout(dropout)
            self.score_fr = nn.Conv2d(fc, n_classes, 1)
            self.upscore = Upscore(n_classes)
            self.out_channels = n_classes
        msra_(self)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """conv1_1 ... pool5."""
        for block, n, _ in VGG16_BLOCKS:
            for i in range(1, n + 1):
                x = getattr(self, f"relu{block}_{i}")(getattr(self, f"conv{block}_{i}")(x))
            x = getattr(self, f"pool{block}")(x)
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        h = self.features(x)
        if self.upto == "pool5":
            return h
        h = self.drop6(self.relu6(self.fc6(h)))
        if self.upto == "fc6":
            return h
        h = self.drop7(self.relu7(self.fc7(h)))
        return self.upscore(self.score_fr(h), size)
