"""TripNet's training step at the cpu profile's size, channels-last (the default): its regions
resized in the input's layout (now) against resized in NCHW and converted for conv1 (before),
side by side, at 1 thread (a `dvc repro` job) and 2 (its pretraining stage); with the check
that both give the same parameters bit for bit after the same steps.

    python benchmarks/tripnet.py            # about 2 minutes on 2 cores
    python benchmarks/tripnet.py --steps 5  # quicker, noisier

Each mode runs `--steps` training steps (forward, the loss, backward, Adam; dropout drawn
from the same seed) from the same net on the same frames, `--repeats` times in turn; the
best round is shown, and "spread" is how much slower the worst was (the machine's noise).
"""

from __future__ import annotations

import argparse
import time

import torch
import torch.nn.functional as F

from trip_exp.approaches import tripnet
from trip_exp.tracking.environment import cpu

SIZE = (135, 240)  # conf/profile/cpu.yaml data.input
WIDTH = 0.0625  # its model.width


def steps(nhwc_regions: bool, frames, targets) -> tuple[float, list[torch.Tensor]]:
    """Seconds per step, and the parameters after the steps."""
    real = tripnet.layout
    if not nhwc_regions:  # as before: regions NCHW whatever the input's layout
        tripnet.layout = lambda x: torch.contiguous_format
    try:
        torch.manual_seed(0)
        net = tripnet.TripNet(3, WIDTH).to(memory_format=torch.channels_last).train()
        optimiser = torch.optim.Adam(net.parameters(), 1e-4)
        torch.manual_seed(1)
        start = time.perf_counter()
        for x, y in zip(frames, targets, strict=True):
            loss = F.cross_entropy(net(x), y)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
        seconds = (time.perf_counter() - start) / len(frames)
    finally:
        tripnet.layout = real
    return seconds, [p.detach().clone() for p in net.parameters()]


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
    print(f"TripNet training step, {SIZE[0]}x{SIZE[1]} input, width {WIDTH}, channels-last;")
    print(f"CPU: {cpu()['model']} ({cpu()['isa']}), torch {torch.__version__}")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        times = {"before": [], "now": []}
        params = {}
        for _ in range(args.repeats):
            for mode in times:
                seconds, params[mode] = steps(mode == "now", frames, targets)
                times[mode].append(seconds)
        pairs = zip(params["before"], params["now"], strict=True)
        same = all(torch.equal(a, b) for a, b in pairs)
        best = {m: min(t) for m, t in times.items()}
        for mode, t in times.items():
            spread = max(t) / min(t) - 1
            print(
                f"  {threads} thread(s), {mode:6s}: {best[mode]:.3f} s/step (spread {spread:.0%})"
            )
        speedup = best["before"] / best["now"]
        print(f"  {threads} thread(s): {speedup:.2f}x; parameters bit-identical: {same}")


if __name__ == "__main__":
    main()
