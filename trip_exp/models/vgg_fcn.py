"""VGG16 FCN-32s (Long et al.) as the paper's nets use it, with Caffe's layer names.

`conv1_1` is padded by 100, pools use ceil mode, fc6/fc7 are 7x7 and 1x1 convolutions, the
2-class `score_fr` is upsampled by a frozen bilinear transposed conv (`upscore`, kernel 64,
stride 32) and cropped at offset 19, so any input size gives a 2 x H x W score map. `width`
scales every hidden channel count (1.0 = the paper's 134M parameters).

`fast_path` (`train.fast_path`, on by default) computes the same function with less work:
conv1_1's zero margins trimmed (margins.py), the head's convolutions on their few pixels as
matmuls, and the bilinear upsampling as two matmuls that make only the cropped pixels. The
values equal the plain computation's up to float rounding (tests/test_fast_path.py).
"""

from __future__ import annotations

from functools import lru_cache

import torch
import torch.nn.functional as F
from torch import nn

from .margins import PAD, adjust, axis_plan

# (block, convolutions, channels) of VGG16.
VGG16_BLOCKS = ((1, 2, 64), (2, 2, 128), (3, 3, 256), (4, 3, 512), (5, 3, 512))
FC_CHANNELS = 4096
CROP_OFFSET = 19
N_CLASSES = 2
CONV_LAYERS = tuple(f"conv{b}_{i}" for b, n, _ in VGG16_BLOCKS for i in range(1, n + 1))
# conv1_1 ... pool5 by block, as (name, kind, padding); conv1_1's 100 is margins.PAD. The
# margins are trimmed between blocks: trimming between layers measured slower (the copies).
FEATURE_BLOCKS = tuple(
    (
        *((f"conv{b}_{i}", "conv", 0 if (b, i) == (1, 1) else 1) for i in range(1, n + 1)),
        (f"pool{b}", "pool", 0),
    )
    for b, n, _ in VGG16_BLOCKS
)
FEATURE_LAYERS = tuple(layer for block in FEATURE_BLOCKS for layer in block)
BLOCK_SHAPES = tuple(tuple((kind, pad) for _, kind, pad in block) for block in FEATURE_BLOCKS)


def scaled(channels: int, width: float) -> int:
    return max(1, round(channels * width))


def msra_(module: nn.Module) -> None:
    """Caffe's `msra` filler (He et al., fan-in) with zero biases, on every conv below."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d | nn.Linear):
            nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def bilinear_filter(size: int) -> torch.Tensor:
    """One axis of the FCN `surgery.interp` kernel (float64)."""
    factor = (size + 1) // 2
    center = factor - 1 if size % 2 == 1 else factor - 0.5
    og = torch.arange(size, dtype=torch.float64)
    return 1 - (og - center).abs() / factor


def bilinear_kernel(channels: int, size: int) -> torch.Tensor:
    """The FCN `surgery.interp` kernel: bilinear per class, nothing across classes."""
    filt1d = bilinear_filter(size)
    weight = torch.zeros(channels, channels, size, size, dtype=torch.float64)
    weight[range(channels), range(channels)] = torch.outer(filt1d, filt1d)
    return weight.float()


@lru_cache(maxsize=64)
def upsampling_matrix(
    n_in: int, n_out: int, device: torch.device, dtype: torch.dtype, size=64, stride=32
) -> torch.Tensor:
    """n_out x n_in: one axis of `Upscore` as a matrix, the crop included, made once per size,
    device and dtype (not copied to the device on every forward). Output pixel y takes filter
    tap y + offset - stride * i of input pixel i."""
    taps = torch.arange(n_out)[:, None] + CROP_OFFSET - stride * torch.arange(n_in)[None, :]
    inside = (taps >= 0) & (taps < size)
    matrix = torch.where(inside, bilinear_filter(size)[taps.clamp(0, size - 1)], 0.0).float()
    return matrix.to(device=device, dtype=dtype)


HEAD_LAYERS = ("fc6", "fc7", "score_fr")


def conv_by_matmul(conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    """An unpadded stride-1 convolution as one matmul of its patches: fc6 is a 7x7 convolution
    on a few dozen pixels, whose weight gradient oneDNN's convolution computes slowly
    (benchmarks/train.py). On the CPU the matmuls are oneDNN's (`OneDNNLinear`), elsewhere
    torch's. Reads an NCHW weight (see `place`) without copying it."""
    kh, kw = conv.kernel_size
    n, _, h, w = x.shape
    shape = (n, conv.out_channels, h - kh + 1, w - kw + 1)
    cols = F.unfold(x, (kh, kw))  # n x (c kh kw) x pixels
    if by_onednn(x):
        rows = cols.transpose(1, 2).reshape(-1, cols.shape[1])  # (n pixels) x (c kh kw)
        out = OneDNNLinear.apply(rows, conv.weight.flatten(1), conv.bias)
        return out.view(n, -1, conv.out_channels).transpose(1, 2).reshape(shape)
    out = conv.weight.flatten(1) @ cols + conv.bias[:, None]
    return out.view(shape)


class OneDNNLinear(torch.autograd.Function):
    """`x @ weight.T + bias` and its gradients in oneDNN's inner product on the CPU, not MKL's
    GEMM: at the pinned level MKL runs its SSE2 branch (kernels.py), which for the head's
    shapes is twice as slow, while oneDNN picks its kernels by instruction set alone (the
    same bits on Intel and AMD: scripts/other_cpus.sh)."""

    @staticmethod
    def forward(ctx, x, weight, bias):
        ctx.save_for_backward(x, weight)
        return _inner_product(x, weight, bias)

    @staticmethod
    def backward(ctx, grad):
        x, weight = ctx.saved_tensors
        grad = grad.contiguous()
        grad_x = _inner_product(grad, weight.t(), None) if ctx.needs_input_grad[0] else None
        grad_w = _inner_product(grad.t().contiguous(), x.t().contiguous(), None)
        return grad_x, grad_w, grad.sum(0)


def _inner_product(x, weight, bias):
    return torch.ops.mkldnn._linear_pointwise(x.contiguous(), weight, bias, "none", [], "")


def by_onednn(x: torch.Tensor) -> bool:
    """Whether a 3x3 convolution of `x` goes to oneDNN directly. ATen sends maps below 20480
    values (block 5's at the cpu profile) to its own im2col and MKL GEMM, slower than oneDNN
    and, at the pinned level, MKL's SSE2 branch (kernels.py); larger maps reach the same
    oneDNN call anyway. fp32 on the CPU only: autocast, vmap and other devices keep ATen's
    choice. The fast path's head matmuls go to oneDNN under the same condition."""
    return (
        x.device.type == "cpu"
        and not torch._C._functorch.is_functorch_wrapped_tensor(x)  # vmap (stacked.py)
        and x.dtype == torch.float32
        and torch.backends.mkldnn.is_available()
        and not torch.is_autocast_enabled("cpu")
    )


def dropout(layer: nn.Dropout, x: torch.Tensor) -> torch.Tensor:
    """`layer` on `x` made NCHW, its mask drawn in memory order (so a channels-last fc6 output,
    the plain convolution's, and an NCHW one, the fast path's matmul, drop the same units for
    the same seed) from uniform draws: `nn.Dropout`'s Bernoulli draws go through MKL's random
    streams on the CPU, three times slower for these few units, and a vendor's code path."""
    x = x.contiguous()
    if not layer.training or layer.p == 0:
        return x
    keep = torch.rand(x.shape, dtype=x.dtype, device=x.device) >= layer.p
    return x * keep / (1 - layer.p)


def head(net: nn.Module, conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    """One of `net`'s fc6, fc7 or score_fr: by matmul on the fast path."""
    if not net.fast_path:
        return conv(x)
    _fits(conv, padding=0)  # any kernel: the matmul takes its patches
    return conv_by_matmul(conv, x)


def _fits(layer: nn.Module, padding: int, kernel: tuple[int, int] | None = None) -> None:
    """The fast path computes these layers its own way: refuse one it does not fit (a layer
    changed in `FCN32s.__init__`) instead of computing another net. Convolutions: stride 1,
    zero `padding`, and `kernel` if given; poolings: 2x2, stride 2, ceil mode."""
    if isinstance(layer, nn.MaxPool2d):
        fits = (layer.kernel_size, layer.stride, layer.padding, layer.ceil_mode) == (2, 2, 0, True)
    else:
        shape = (layer.stride, layer.dilation, layer.groups, layer.padding_mode, layer.padding)
        fits = shape == ((1, 1), (1, 1), 1, "zeros", (padding, padding))
        fits = fits and kernel in (None, layer.kernel_size)
    if not fits:
        raise ValueError(
            f"train.fast_path does not fit {layer} (models/margins.py plans 3x3 stride-1 "
            "convolutions and 2x2 ceil poolings): update it, or set train.fast_path=false"
        )


def place(net: nn.Module, device, fmt: torch.memory_format) -> nn.Module:
    """`net` on `device` with its weights in `fmt` (`train.channels_last`), except the matmul
    head's on the fast path, which stay NCHW: flat, as the matmul reads them and fused Adam
    updates them (a channels-last fc6 cost a copy of it in every Adam step)."""
    net.to(device, memory_format=fmt)
    for m in net.modules():
        if isinstance(m, FCN32s):
            m.memory_format = fmt
        if isinstance(m, Upscore):
            bilinear = bilinear_kernel(m.in_channels, m.kernel_size[0]).to(m.weight)
            m.separable = torch.equal(m.weight, bilinear)
        if getattr(m, "fast_path", False):
            for name in HEAD_LAYERS:
                if isinstance(layer := getattr(m, name, None), nn.Conv2d):
                    layer.to(memory_format=torch.contiguous_format)
    return net


def set_fast_path(net: nn.Module, on: bool) -> nn.Module:
    """`train.fast_path` on every module of `net` that has one."""
    for m in net.modules():
        if hasattr(m, "fast_path"):
            m.fast_path = on
    return net


class Upscore(nn.ConvTranspose2d):
    """Fixed bilinear x32 upsampling then the crop back to the input size; never trained."""

    def __init__(self, n_classes: int = N_CLASSES):
        super().__init__(n_classes, n_classes, kernel_size=64, stride=32, bias=False)
        with torch.no_grad():
            self.weight.copy_(bilinear_kernel(n_classes, 64))
        self.weight.requires_grad_(False)
        self.separable = True  # the bilinear kernel is; `place` checks the loaded one
        self.fast_path = True

    def forward(self, score: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        if self.fast_path and self.separable:  # only the pixels the crop keeps
            h, w = size
            rows = upsampling_matrix(score.shape[-2], h, score.device, score.dtype)
            cols = upsampling_matrix(score.shape[-1], w, score.device, score.dtype)
            return rows @ score @ cols.T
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
        self.fast_path = True  # `train.fast_path` (set_fast_path)
        self.memory_format = torch.contiguous_format  # its activations' (place)
        if upto not in ("pool5", "fc6", "score"):
            raise ValueError(f"upto must be pool5, fc6 or score, not {upto!r}")
        self.upto = upto
        self.source = source  # the pre-trained NYUDv2 net this stream starts from: rgb or hha
        c_in = in_channels
        for block, n, channels in VGG16_BLOCKS:
            c = scaled(channels, width)
            for i in range(1, n + 1):
                pad = PAD if (block, i) == (1, 1) else 1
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
        """conv1_1 ... pool5; on the fast path, on maps with their margins trimmed."""
        if not self.fast_path:
            for name, kind, _ in FEATURE_LAYERS:
                x = self._layer(name, kind, x)
            return x
        rows, cols = axis_plan(x.shape[-2], BLOCK_SHAPES), axis_plan(x.shape[-1], BLOCK_SHAPES)
        fmt = self.memory_format
        (_, (top, bottom)), (_, (left, right)) = rows[0], cols[0]
        x = F.pad(x, (PAD - left, PAD - right, PAD - top, PAD - bottom))
        for k, block in enumerate(FEATURE_BLOCKS):
            if k:
                x = adjust(x, rows[k], cols[k], fmt)
            for name, kind, pad in block:
                _fits(getattr(self, name), PAD if name == "conv1_1" else pad, (3, 3))
                x = self._layer(name, kind, x, padded=name == "conv1_1")
        return adjust(x, rows[-1], cols[-1], fmt)

    def _layer(self, name: str, kind: str, x: torch.Tensor, padded: bool = False):
        layer = getattr(self, name)
        if kind == "pool":
            return layer(x)
        if padded:  # conv1_1 on an input that already has its (trimmed) margin
            x = F.conv2d(x, layer.weight, layer.bias)
        elif self.fast_path and by_onednn(x):
            x = torch.mkldnn_convolution(
                x, layer.weight, layer.bias, layer.padding, (1, 1), (1, 1), 1
            )
        else:
            x = layer(x)
        return getattr(self, name.replace("conv", "relu"))(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        h = self.features(x)
        if self.upto == "pool5":
            return h
        h = dropout(self.drop6, self.relu6(head(self, self.fc6, h)))
        if self.upto == "fc6":
            return h
        h = dropout(self.drop7, self.relu7(head(self, self.fc7, h)))
        return self.upscore(head(self, self.score_fr, h), size)
