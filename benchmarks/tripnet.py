"""TripNet's training step at the cpu profile's size (channels-last, the default): its regions
at AlexNet's 227 pixels (the crop before 2026-12-25) against the cpu profile's
`profile.tripnet_crop` (115), side by side, at 1 thread (a `dvc repro` job, its pretraining
included) and 2; with each step's FLOPs and what the pipeline spends on TripNet at each (5
seeds of 600 fine-tuning steps, 1000 pretraining steps, validation left out).

    python benchmarks/tripnet.py            # about 2 minutes on 2 cores
    python benchmarks/tripnet.py --steps 5  # quicker, noisier

Each crop runs `--steps` training steps (forward, the loss, backward, Adam) from the same net
on the same frames, `--repeats` times in turn; the best round is shown, and "spread" is how
much slower the worst was (the machine's noise).
"""

from __future__ import annotations

import argparse
import time

import trip_exp  # noqa: F401  pins the kernels' SIMD level before torch loads (kernels.py)

# isort: split
import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

from trip_exp.approaches import tripnet
from trip_exp.kernels import requested
from trip_exp.tracking.environment import cpu

SIZE = (135, 240)  # conf/profile/cpu.yaml data.input
WIDTH = 0.0625  # its model.width
CROPS = {"before": 227, "now": 115}  # AlexNet's; conf/profile/cpu.yaml profile.tripnet_crop
STEPS = {"fine-tuning": 5 * 600, "pretraining": 1000}  # conf/profile/cpu.yaml, 5 seeds


def net(crop: int) -> tripnet.TripNet:
    torch.manual_seed(0)
    return tripnet.TripNet(3, WIDTH, crop=crop).to(memory_format=torch.channels_last).train()


def seconds_per_step(crop: int, frames, targets) -> float:
    model = net(crop)
    optimiser = torch.optim.Adam(model.parameters(), 1e-4)
    start = time.perf_counter()
    for x, y in zip(frames, targets, strict=True):
        loss = F.cross_entropy(model(x), y)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
    return (time.perf_counter() - start) / len(frames)


def gflop_per_step(crop: int, frame, target) -> float:
    model = net(crop)
    with FlopCounterMode(display=False) as counter:
        F.cross_entropy(model(frame), target).backward()
    return counter.get_total_flops() / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    g = torch.Generator().manual_seed(2)
    frames = [
        torch.randn(1, 3, *SIZE, generator=g).contiguous(memory_format=torch.channels_last)
        for _ in range(args.steps)
    ]
    targets = [torch.randint(0, 2, (1, *SIZE), generator=g) for _ in range(args.steps)]
    side, _, _, _ = net(CROPS["now"]).grid(*SIZE)
    print(f"TripNet training step, {SIZE[0]}x{SIZE[1]} input ({side}-pixel regions), width {WIDTH}")
    machine = f"{cpu()['model']} ({cpu()['isa']})"
    print(f"CPU: {machine}, kernels {requested()}, torch {torch.__version__}")
    flops = {m: gflop_per_step(c, frames[0], targets[0]) for m, c in CROPS.items()}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        times = {m: [] for m in CROPS}
        for _ in range(args.repeats):
            for mode, crop in CROPS.items():
                times[mode].append(seconds_per_step(crop, frames, targets))
        best = {m: min(t) for m, t in times.items()}
        for mode, t in times.items():
            print(
                f"  {threads} thread(s), crop {CROPS[mode]} ({mode}): {best[mode]:.3f} s/step, "
                f"{flops[mode]:.2f} GFLOP/step, {flops[mode] / best[mode]:.0f} GFLOP/s "
                f"(spread {max(t) / min(t) - 1:.0%})"
            )
        print(f"  {threads} thread(s): {best['before'] / best['now']:.2f}x")
        if threads == 1:
            for what, n in STEPS.items():
                cost = ", ".join(f"crop {CROPS[m]} {n * best[m] / 60:.1f}" for m in CROPS)
                print(f"    {what} ({n} steps), core-minutes: {cost}")


if __name__ == "__main__":
    main()
