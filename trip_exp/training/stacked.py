"""K independent nets of one architecture trained in one computation: the folds of an
approach, each with its own frames, frame order, optimiser state, validation and best
snapshot, under one `TrainSettings`: exactly `train.train`'s protocol, only computed together.

Each net keeps its own parameters (so its own torch optimiser steps them, as in the plain
loop); every step stacks them along a new first axis and runs the K forward passes as one
`torch.vmap` of `torch.func.functional_call`, which turns each layer's K convolutions into
one grouped convolution. The summed loss's gradient with respect to net k's parameters is
net k's own loss gradient, so one backward pass trains all K. With dropout, each net draws
its own masks (`randomness="different"`), so the numbers differ from the plain loop's by
those draws only; with dropout off they agree to float tolerance (tests/test_stacked.py).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence

import torch
import torch.nn.functional as F
from omegaconf import DictConfig
from torch import nn
from torch.func import functional_call

from trip_exp.data.dataset import Sample
from trip_exp.models import place
from trip_exp.progress import bar as progress_bar

from .loop import (
    TrainResult,
    TrainSettings,
    _check,
    autocast,
    frame_order,
    make_optimiser,
    resolve_device,
    validation_point,
)


def stacks_folds(cfg: DictConfig) -> bool:
    """`train.stack`: folds, off, or auto (on CUDA, where one stacked step replaces K small
    ones; off on CPU, where it measured no faster than one net per core)."""
    mode = str(cfg.train.get("stack", "off"))
    if mode == "auto":
        return resolve_device(cfg.train.device).type == "cuda"
    return mode == "folds"


def _same_architecture(models: Sequence[nn.Module]) -> None:
    shapes = [[(n, p.shape) for n, p in m.named_parameters()] for m in models]
    if any(s != shapes[0] for s in shapes[1:]) or len({type(m) for m in models}) != 1:
        raise ValueError("stacked training needs nets of one architecture")


def stacked_forward(models: Sequence[nn.Module]) -> Callable:
    """`forward(*inputs)`: each input K x N x C x H x W, net k on slice k; returns K x N x 2
    x H x W. The parameters are stacked anew on every call, so gradients reach each net's
    own parameters."""
    skeleton = copy.deepcopy(models[0]).to("meta")  # the structure; the tensors come per call
    # Each name's K tensors, looked up once: training and snapshot loads change them in place.
    tensors = {}
    for kind in ("named_parameters", "named_buffers"):
        own = [dict(getattr(m, kind)()) for m in models]
        tensors[kind] = {n: [o[n] for o in own] for n, _ in getattr(models[0], kind)()}

    def one(params, buffers, *inputs):
        return functional_call(skeleton, (params, buffers), inputs)

    batched = torch.vmap(one, randomness="different")

    def forward(*inputs: torch.Tensor) -> torch.Tensor:
        params, buffers = (
            {n: torch.stack(ts) for n, ts in tensors[kind].items()}
            for kind in ("named_parameters", "named_buffers")
        )
        skeleton.train(models[0].training)
        return batched(params, buffers, *inputs)

    return forward


def _check_stack(models, train_sets, val_sets, seeds) -> None:
    if not (len(models) == len(train_sets) == len(val_sets) == len(seeds)):
        raise ValueError("one train set, val set and seed per net")
    _same_architecture(models)
    if any(not s for s in train_sets):
        raise ValueError("no training frames")


def _losses(forward, samples, reduction: str, device, amp) -> torch.Tensor:
    """Net k's loss on its own frame `samples[k]`, for every k (a K vector)."""
    inputs = [
        torch.stack([s.inputs[i] for s in samples]).unsqueeze(1).to(device)
        for i in range(len(samples[0].inputs))
    ]
    targets = torch.stack([s.target for s in samples]).to(device)  # K x H x W
    with autocast(device, amp):
        scores = forward(*inputs)[:, 0]  # K x 2 x H x W
    pixel_losses = F.cross_entropy(scores.float(), targets, reduction="none")
    # Each net's loss reduced alone, as the plain loop does (a batched reduction may round
    # otherwise).
    return torch.stack([p.sum() if reduction == "sum" else p.mean() for p in pixel_losses])


def _step(losses: torch.Tensor, optimisers, it: int) -> list[float]:
    """One optimiser step of every net from the sum of their losses; the K loss values."""
    values = losses.detach().tolist()
    for v in values:
        _check(v, it, "training")
    for o in optimisers:
        o.zero_grad(set_to_none=True)
    losses.sum().backward()
    for o in optimisers:
        o.step()
    return values


def train_stacked(
    models: Sequence[nn.Module],
    train_sets: Sequence[Sequence[Sample]],
    val_sets: Sequence[Sequence[Sample]],
    settings: TrainSettings,
    seeds: Sequence[int],
    desc: str = "train",
    progress: bool = True,
    on_validate: Sequence[Callable | None] | None = None,
) -> list[TrainResult]:
    """`train.train` for K nets of one architecture at once, under one `settings`: net k on
    `train_sets[k]` in `seeds[k]`'s frame order, with an optimiser of its own; each ends
    holding its lowest-validation-loss snapshot."""
    k = len(models)
    _check_stack(models, train_sets, val_sets, seeds)
    device, fmt = resolve_device(settings.device), torch.contiguous_format  # vmap's own layout
    for m in models:
        place(m, device, fmt).train()
    amp, iterations, val_every = settings.amp, settings.iterations, settings.val_every
    pixels = int(train_sets[0][0].target.numel())
    opt = settings.optimiser
    optimisers = [make_optimiser(m, opt, pixels, settings.fast_path) for m in models]
    reduction = opt.loss
    orders = [frame_order(frames, seed) for frames, seed in zip(train_sets, seeds, strict=True)]
    results = [TrainResult(0, math.inf, iterations=iterations) for _ in models]
    best: list[dict | None] = [None] * k
    on_validate = list(on_validate or [None] * k)
    forward = stacked_forward(models)
    start = time.perf_counter()
    bar = progress_bar(range(1, iterations + 1), desc=f"{desc} x{k}", show=progress, leave=False)
    for it in bar:
        losses = _losses(forward, [next(order) for order in orders], reduction, device, amp)
        values = _step(losses, optimisers, it)
        for j in range(k):
            results[j].train_history.append((it, values[j]))
        if it % val_every == 0 or it == iterations:
            for j, (model, result) in enumerate(zip(models, results, strict=True)):
                at = (it, values[j], val_sets[j], reduction, device, amp, fmt, on_validate[j])
                state = validation_point(model, result, *at)
                best[j] = state if state is not None else best[j]
            vals = [r.val_history[-1][1] for r in results]
            bar.set_postfix(
                loss=f"{sum(values) / k:.4g}",
                val=f"{sum(vals) / k:.4g}",
                best=",".join(str(r.best_iteration) for r in results),
            )
    seconds = time.perf_counter() - start
    for model, state, result in zip(models, best, results, strict=True):
        if state is not None:
            model.load_state_dict(state)
        result.seconds = seconds / k  # each net's share of the computation
    return results
