"""Training one net as the paper did (docs/facts.md §2, §5): Caffe-style SGD parameter groups, batch
size 1, validation every N iterations, the lowest-validation-loss snapshot kept for testing.

Caffe's SGD update v = mu v + lr (g + wd w), w -= v equals torch's SGD with a fixed rate, so
torch.optim.SGD gives Caffe's numbers. Biases learn at `bias_lr_mult` x the rate with no
weight decay; the bilinear upsampling is frozen (requires_grad False) and left out.
"""

from __future__ import annotations

import copy
import functools
import math
import platform
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig
from torch import nn

from trip_exp.data.dataset import Sample
from trip_exp.errors import UserError
from trip_exp.models import place
from trip_exp.progress import bar as progress_bar

ROLES = ("base", "final", "first", "shared")
MULTIPLIERS = ("bias_lr_mult", "final_lr_mult", "first_lr_mult", "shared_lr_mult")


class TrainingError(UserError, RuntimeError):
    """Training cannot go on (a NaN or infinite loss); says which iteration and loss."""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def layer_role(model: nn.Module, name: str) -> str:
    """Which learning-rate multiplier a parameter takes: the final (score) layers, the roles
    a net gives its own top-level layers (`layer_roles`: early fusion's first layer, mid
    fusion's shared layers, TripNet's classifier), or the base rate."""
    layer = name.rsplit(".", 1)[0]
    if layer.rsplit(".", 1)[-1] == "score_fr":
        return "final"
    return getattr(model, "layer_roles", {}).get(layer, "base")


@dataclass(frozen=True)
class OptimiserSettings:
    """What the optimiser of a training is (`optimiser.*`): its name, rate, decay and the
    per-layer multipliers, and the loss its steps follow."""

    name: str  # sgd_caffe | adam
    lr: float
    weight_decay: float
    loss: str  # sum | mean: the frame loss's reduction
    bias_lr_mult: float = 1.0
    final_lr_mult: float = 1.0
    first_lr_mult: float = 1.0
    shared_lr_mult: float = 1.0
    momentum: float | None = None  # sgd_caffe's
    betas: tuple[float, ...] | None = None  # adam's

    @classmethod
    def from_config(cls, opt: Mapping) -> OptimiserSettings:
        """From `cfg.optimiser` or a recipe of the same keys (the pretraining's)."""
        momentum, betas = opt.get("momentum"), opt.get("betas")
        return cls(
            name=str(opt["name"]),
            lr=float(opt["lr"]),
            weight_decay=float(opt["weight_decay"]),
            loss=str(opt["loss"]),
            **{k: float(opt[k]) for k in MULTIPLIERS},
            momentum=None if momentum is None else float(momentum),
            betas=None if betas is None else tuple(float(b) for b in betas),
        )

    def __post_init__(self):
        own = {"sgd_caffe": "momentum", "adam": "betas"}.get(self.name)
        if own is not None and getattr(self, own) is None:
            raise ValueError(f"optimiser {self.name} needs optimiser.{own}")


@dataclass(frozen=True)
class TrainSettings:
    """Everything the loop reads, made from the config at the entry point (`from_config`) or
    from a recipe of its own (the pretraining's); the loop sees no config."""

    iterations: int
    val_every: int
    optimiser: OptimiserSettings
    # How it is computed (other float rounding, so other bits): the plain computation unless
    # asked for.
    device: str = "auto"  # auto | cpu | cuda | cuda:<n>
    amp: bool = False
    channels_last: bool = False
    fast_path: bool = False

    @classmethod
    def from_config(cls, cfg: DictConfig) -> TrainSettings:
        """A fold's settings: `train.*` and `optimiser.*`."""
        t = cfg.train
        return cls(
            iterations=int(t.iterations),
            val_every=int(t.val_every),
            optimiser=OptimiserSettings.from_config(cfg.optimiser),
            device=str(t.device),
            amp=bool(t.amp),
            channels_last=bool(t.channels_last),
            fast_path=bool(t.fast_path),
        )


def param_groups(model: nn.Module, opt: OptimiserSettings, lr: float, weight_decay: float):
    mults = {
        "base": 1.0,
        "final": opt.final_lr_mult,
        "first": opt.first_lr_mult,
        "shared": opt.shared_lr_mult,
    }
    groups: dict[tuple[str, bool], dict] = {}
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        role, is_bias = layer_role(model, name), name.endswith("bias")
        key = (role, is_bias)
        if key not in groups:
            groups[key] = {
                "params": [],
                "names": [],
                "name": f"{role}.{'bias' if is_bias else 'weight'}",
                "lr": lr * mults[role] * (opt.bias_lr_mult if is_bias else 1.0),
                "weight_decay": 0.0 if is_bias else weight_decay,
            }
        groups[key]["params"].append(p)
        groups[key]["names"].append(name)
    return list(groups.values())


def make_optimiser(
    model: nn.Module, opt: OptimiserSettings, pixels: int, fused: bool = False
) -> torch.optim.Optimizer:
    """SGD (Caffe) or Adam. With `loss: mean`, SGD's rate is multiplied and its weight decay
    divided by the pixel count, so each step equals the summed-loss step. Adam's steps do
    not depend on the loss scale, so they are left as they are. `fused` (`train.fast_path`):
    Adam's update in one kernel per step, the same arithmetic up to rounding."""
    lr, wd = opt.lr, opt.weight_decay
    if opt.loss not in ("sum", "mean"):
        raise ValueError(f"optimiser.loss must be sum or mean, not {opt.loss!r}")
    if opt.name == "sgd_caffe":
        if opt.loss == "mean":
            lr, wd = lr * pixels, wd / pixels
        groups = param_groups(model, opt, lr, wd)
        return torch.optim.SGD(groups, lr=lr, momentum=opt.momentum)
    if opt.name == "adam":
        groups = param_groups(model, opt, lr, wd)
        return torch.optim.Adam(groups, lr=lr, betas=opt.betas, fused=fused or None)
    raise ValueError(f"unknown optimiser {opt.name!r}; choose sgd_caffe or adam")


def memory_format(settings: TrainSettings) -> torch.memory_format:
    """`train.channels_last`: NHWC activations, measured 1.3-1.5x faster per step on CPU for
    these thin nets (benchmarks/train.py); the numbers differ from NCHW's by float rounding."""
    return torch.channels_last if settings.channels_last else torch.contiguous_format


def forward(model: nn.Module, sample: Sample, device, fmt=torch.contiguous_format):
    inputs = [
        x.unsqueeze(0).to(device, non_blocking=True).contiguous(memory_format=fmt)
        for x in sample.inputs
    ]
    return model(*inputs)


def frame_loss(scores: torch.Tensor, sample: Sample, reduction: str, device) -> torch.Tensor:
    target = sample.target.unsqueeze(0).to(device, non_blocking=True)
    return F.cross_entropy(scores.float(), target, reduction=reduction)


@dataclass
class TrainResult:
    best_iteration: int
    best_val_loss: float
    val_history: list[tuple[int, float]] = field(default_factory=list)
    train_history: list[tuple[int, float]] = field(default_factory=list)
    seconds: float = 0.0
    iterations: int = 0


def validate(
    model, samples: Sequence[Sample], reduction: str, device, amp: bool, fmt=torch.contiguous_format
) -> float:
    """Mean over frames of each frame's loss, in eval mode (no dropout)."""
    model.eval()
    total = 0.0
    with torch.no_grad(), autocast(device, amp):
        for s in samples:
            total += float(frame_loss(forward(model, s, device, fmt), s, reduction, device))
    model.train()
    return total / max(1, len(samples))


def autocast(device: torch.device, amp: bool):
    """`train.amp`: bfloat16 autocast, on CUDA and on CPU (oneDNN's AMX or AVX512-BF16
    kernels; about 1.25x per step on Sapphire Rapids, benchmarks/train.py). Other rounding,
    so other numbers than fp32's: off by default."""
    if amp and device.type == "cpu":
        _check_cpu_bf16()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=amp)


def cpu_has_native_bf16() -> bool:
    """AVX512-BF16 or AMX on x86 (oneDNN's own bf16 check is true for any AVX-512 CPU, where
    it emulates bf16); elsewhere (Arm) oneDNN's check."""
    if platform.machine().lower() in ("x86_64", "amd64", "i386", "i686"):
        return torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


@functools.cache
def _check_cpu_bf16() -> None:
    if not cpu_has_native_bf16():
        warnings.warn(
            "train.amp=true on a CPU without native bfloat16 (AVX512-BF16 or AMX): "
            "the emulated kernels are slower than fp32; set train.amp=false",
            stacklevel=3,
        )


def _check(loss: float, iteration: int, what: str) -> None:
    if not math.isfinite(loss):
        raise TrainingError(
            f"{what} loss is {loss} at iteration {iteration}: lower optimiser.lr "
            "(or use optimiser.loss=mean with a rate scaled to match)"
        )


def frame_order(frames: Sequence[Sample], seed: int) -> Iterator[Sample]:
    """The training frames without end, each pass over them in a fresh random order drawn
    from a generator of their own (so the order depends on the seed alone)."""
    order = torch.Generator().manual_seed(int(seed))
    while True:
        queue = torch.randperm(len(frames), generator=order).tolist()
        while queue:
            yield frames[queue.pop()]


def validation_point(
    model,
    result: TrainResult,
    it: int,
    train_loss: float,
    val_set,
    reduction,
    device,
    amp,
    fmt,
    on_validate=None,
) -> dict | None:
    """One validation of a net being trained: its loss on `val_set` (the training loss when
    there is none) into `result`, `on_validate` told, and the net's state returned when it is
    the best so far (else None)."""
    if val_set:
        val = validate(model, val_set, reduction, device, amp, fmt)
        _check(val, it, "validation")
    else:
        val = train_loss
    result.val_history.append((it, val))
    if on_validate is not None:
        since = result.val_history[-2][0] if len(result.val_history) > 1 else 0
        on_validate(result.train_history[since:], (it, val))
    if val < result.best_val_loss:
        result.best_val_loss, result.best_iteration = val, it
        return copy.deepcopy(model.state_dict())
    return None


def train(
    model: nn.Module,
    train_set: Sequence[Sample],
    val_set: Sequence[Sample],
    settings: TrainSettings,
    seed: int,
    desc: str = "train",
    progress: bool = True,
    on_validate=None,
) -> TrainResult:
    """Train in place for `settings.iterations` steps of one frame each; the model ends holding
    the snapshot with the lowest validation loss (the last one when there is no val set).
    `on_validate(train_losses, (iteration, val_loss))`, if given, sees each validation with
    the training losses since the one before, as (iteration, loss) pairs (live logging)."""
    if not any(p.requires_grad for p in model.parameters()):
        raise ValueError("the model has nothing to train")
    if not train_set:
        raise ValueError("no training frames")
    device, fmt = resolve_device(settings.device), memory_format(settings)
    place(model, device, fmt).train()
    pixels = int(train_set[0].target.numel())
    optimiser = make_optimiser(model, settings.optimiser, pixels, settings.fast_path)
    reduction, amp = settings.optimiser.loss, settings.amp
    iterations, val_every = settings.iterations, settings.val_every
    frames = frame_order(train_set, seed)
    result = TrainResult(best_iteration=0, best_val_loss=math.inf, iterations=iterations)
    best_state = None
    start = time.perf_counter()
    bar = progress_bar(range(1, iterations + 1), desc=desc, show=progress, leave=False)
    for it in bar:
        sample = next(frames)
        with autocast(device, amp):
            loss = frame_loss(forward(model, sample, device, fmt), sample, reduction, device)
        value = float(loss.detach())
        _check(value, it, "training")
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        result.train_history.append((it, value))
        if it % val_every == 0 or it == iterations:
            state = validation_point(
                model, result, it, value, val_set, reduction, device, amp, fmt, on_validate
            )
            best_state = state if state is not None else best_state
            val = result.val_history[-1][1]
            bar.set_postfix(loss=f"{value:.4g}", val=f"{val:.4g}", best=result.best_iteration)
    if best_state is not None:
        model.load_state_dict(best_state)
    result.seconds = time.perf_counter() - start
    return result


def trip_probability(scores: torch.Tensor) -> torch.Tensor:
    return torch.softmax(scores.float(), dim=1)[:, 1]


def predict(
    model: nn.Module, samples: Sequence[Sample], settings: TrainSettings, progress: bool = False
) -> list[np.ndarray]:
    """Trip probabilities (float32, the frame's own size) for each sample, in eval mode."""
    device, fmt = resolve_device(settings.device), memory_format(settings)
    place(model, device, fmt).eval()
    out = []
    with torch.no_grad(), autocast(device, settings.amp):
        for s in progress_bar(samples, desc="predict", show=progress, leave=False):
            prob = trip_probability(forward(model, s, device, fmt))[0].cpu().numpy()
            h, w = s.shape
            if prob.shape != (h, w):
                prob = cv2.resize(prob, (w, h), interpolation=cv2.INTER_LINEAR)
            out.append(np.clip(prob, 0.0, 1.0).astype(np.float32))
    return out
