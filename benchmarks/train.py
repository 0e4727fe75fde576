"""Training throughput: seconds per net-iteration of the plain loop (NCHW, the plain
computation: as before `train.channels_last` and `train.fast_path`), with channels-last, with
channels-last and the fast path (the defaults), K such nets stacked in one step
(`train.stack=folds`) and, on CPU, the fast path under bf16 autocast (`train.amp=true`: other
rounding, not the default), side by side, at the cpu and paper profiles; with the achieved
GFLOP/s, the machine's measured fp32 matmul peak and each arrangement's peak memory. GFLOP/s
counts the plain net's FLOPs, the work every mode does the equivalent of; the header also
gives the fast path's own count.

    python benchmarks/train.py                 # cpu profile (about 6 minutes on 2 cores)
    python benchmarks/train.py --paper         # and the paper profile (about 10 minutes more)
    TRIP_EXP_KERNELS=native python benchmarks/train.py   # at the CPU's widest (native bf16)

At the pipeline's pinned level (AVX2, trip_exp/kernels.py) unless TRIP_EXP_KERNELS says otherwise.

Every figure runs `training.loop.train` / `training.stacked.train_stacked` themselves on
frames of the profile's input size, in a fresh process each (so peak memory is its own).
"2 jobs x 1 thread" is how `dvc repro` runs on 2 cores: two processes side by side, their
throughputs added. The modes take turns for `--repeats` rounds and each shows its best round;
"spread" is how much slower its worst round was (the machine's noise).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import trip_exp  # noqa: F401  pins the kernels' SIMD level before torch loads (kernels.py)

# isort: split
import torch

from trip_exp.tools import cpu_check

PROFILES = {"cpu": (60, 4), "paper": (3, 2)}  # iterations timed, nets stacked
# mode: (train.channels_last, train.fast_path, stacked, train.amp). On CUDA every mode runs
# with train.amp (`config`), so fast_path_bf16 would repeat fast_path and is left out there.
MODES = {
    "plain": (False, False, False, False),
    "channels_last": (True, False, False, False),
    "fast_path": (True, True, False, False),
    "stacked": (True, True, True, False),
    "fast_path_bf16": (True, True, False, True),
}


def config(profile: str, mode: str, iterations: int, device: str):
    """The profile's own config (`conf/`) for one colour net from msra noise, trained with
    Adam (the cpu profile's optimiser) for `iterations` steps."""
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR

    overrides = [f"profile={profile}", "fusion=none", "modality=rgb", "model.init=msra"]
    overrides += ["optimiser=adam", f"train.iterations={iterations}"]
    overrides += [f"train.val_every={iterations}", f"train.device={device}"]
    channels_last, fast, _, amp = MODES[mode]
    amp = amp or device.startswith("cuda")
    overrides += [f"train.amp={amp}", f"train.channels_last={channels_last}"]
    overrides += [f"train.fast_path={fast}"]
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides)


def input_size(cfg) -> tuple[int, int]:
    return int(cfg.data.input.height), int(cfg.data.input.width)


def flops_per_step(profile: str, mode: str = "plain") -> float:
    """FLOPs of one training step of one net (forward and backward), counted by torch. Torch's
    counter has no formula for the oneDNN calls the fast path makes on the CPU
    (`vgg_fcn.by_onednn`), so it counts the same layers routed through ATen's own ops."""
    from unittest import mock

    from torch.utils.flop_counter import FlopCounterMode

    from trip_exp.approaches import build_model

    cfg = config(profile, mode, 1, "cpu")
    net = build_model(cfg)
    x = torch.randn(1, 3, *input_size(cfg))
    with mock.patch("trip_exp.models.vgg_fcn.by_onednn", return_value=False):
        with FlopCounterMode(display=False) as counter:
            net(x).sum().backward()
    return float(counter.get_total_flops())


def worker(profile: str, mode: str, threads: int, device: str) -> dict:
    from trip_exp.approaches import build_model
    from trip_exp.training.loop import TrainSettings, train
    from trip_exp.training.stacked import train_stacked

    torch.set_num_threads(threads)
    iterations, k = PROFILES[profile]
    stacked = MODES[mode][2]
    nets = k if stacked else 1
    cfg = config(profile, mode, iterations, device)
    frames = cpu_check.frames(cfg, 8)  # random frames of the profile's input size
    timed, warm = (TrainSettings.from_config(c) for c in (cfg, config(profile, mode, 2, device)))
    torch.manual_seed(0)
    models = [build_model(cfg) for _ in range(nets)]
    if stacked:
        train_stacked(models, [frames] * k, [[]] * k, warm, range(k), progress=False)
        start = time.perf_counter()
        train_stacked(models, [frames] * k, [[]] * k, timed, range(k), progress=False)
    else:
        train(models[0], frames, [], warm, 0, progress=False)
        start = time.perf_counter()
        train(models[0], frames, [], timed, 0, progress=False)
    seconds = (time.perf_counter() - start) / (iterations * nets)
    peak_mb = resident_peak_mb()
    if device.startswith("cuda"):
        peak_mb = torch.cuda.max_memory_allocated() / 2**20
    return {"seconds": seconds, "peak_mb": peak_mb}


def resident_peak_mb() -> float:
    """This process's peak resident memory. `ru_maxrss` would not do: a child started by
    fork and exec reports its parent's peak when that is higher (Linux keeps it)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def run_workers(profile: str, mode: str, threads: int, jobs: int, device: str) -> dict:
    cmd = [sys.executable, __file__, "--worker", profile, mode, str(threads), device]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(jobs)]
    results = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"worker {mode} failed")
        results.append(json.loads(out.strip().splitlines()[-1]))
    rate = sum(1 / r["seconds"] for r in results)  # net-iterations per second, all jobs
    return {"rate": rate, "peak_mb": max(r["peak_mb"] for r in results)}


def matmul_peak(threads: int, n: int = 2048) -> tuple[float, str]:
    """GFLOP/s of an n x n fp32 matmul and what ran it: on the CPU, oneDNN's inner product at
    the process's kernel level, as the fast path's head runs its matmuls (`vgg_fcn.by_onednn`);
    MKL's GEMM runs its SSE2 branch at the pinned level (trip_exp/kernels.py), half of what
    the instruction set can do."""
    from trip_exp.models.vgg_fcn import _inner_product, by_onednn

    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    onednn = by_onednn(a)
    mm = (lambda x, y: _inner_product(x, y, None)) if onednn else torch.mm
    for _ in range(3):
        mm(a, b)
    start, reps = time.perf_counter(), 10
    for _ in range(reps):
        mm(a, b)
    gflops = 2 * n**3 * reps / (time.perf_counter() - start) / 1e9
    return gflops, "oneDNN inner product" if onednn else "torch.mm"


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--paper", action="store_true", help="also the paper profile")
    p.add_argument(
        "--device",
        default="cuda" if torch.cuda.is_available() else "cpu",
        help="cpu, cuda or cuda:<n> (default: cuda where there is one). On CUDA every mode "
        "runs with train.amp (bf16), so the fast_path_bf16 mode is left out, and one "
        "arrangement (1 job) is timed",
    )
    p.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="rounds per mode at the cpu profile, the best kept (default: 3)",
    )
    p.add_argument("--worker", nargs=4, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        profile, mode, threads, device = args.worker
        print(json.dumps(worker(profile, mode, int(threads), device)))
        return
    cores = os.cpu_count() or 1
    name = torch.cuda.get_device_name() if args.device.startswith("cuda") else f"{cores} cores"
    print(f"device: {args.device} ({name}), torch {torch.__version__}")
    measured = {t: matmul_peak(t) for t in sorted({1, min(2, cores)})}
    peaks = {t: v for t, (v, _) in measured.items()}
    print(
        f"fp32 matmul peak ({measured[1][1]}): "
        + ", ".join(f"{v:.0f} GFLOP/s on {t} thread(s)" for t, v in peaks.items())
    )
    arrangements = [(1, 1), (2, 1), (1, 2)] if args.device == "cpu" else [(1, 1)]
    modes = [m for m in MODES if args.device == "cpu" or not MODES[m][3]]
    for profile in ["cpu", "paper"] if args.paper else ["cpu"]:
        flops, fast = flops_per_step(profile), flops_per_step(profile, "fast_path")
        iterations, k = PROFILES[profile]
        shown = config(profile, "plain", iterations, "cpu")
        width, size = float(shown.model.width), input_size(shown)
        print(
            f"\nprofile {profile}: width {width}, input {size[0]} x {size[1]}, "
            f"{flops / 1e9:.2f} GFLOP per net-iteration ({fast / 1e9:.2f} on the fast path), "
            f"{iterations} iterations timed"
        )
        print(
            f"{'arrangement':<22} {'mode':<16} {'s/net-it':>9} {'net-it/s':>9} "
            f"{'GFLOP/s':>8} {'% peak':>7} {'vs plain':>9} {'peak MB':>8} {'spread':>8}"
        )
        rows = [(j, t) for j, t in arrangements if profile == "cpu" or j == 1]
        if profile == "paper" and args.device == "cpu":
            rows = [(1, min(2, cores))]
        repeats = args.repeats if profile == "cpu" else 1
        for jobs, threads in rows:
            # The modes take turns, `repeats` rounds, and each keeps its best round: on a shared
            # machine a neighbour's load then slows a round of every mode, not one mode's only.
            rounds = [
                {mode: run_workers(profile, mode, threads, jobs, args.device) for mode in modes}
                for _ in range(repeats)
            ]
            base = None
            for mode in modes:
                r = max((rnd[mode] for rnd in rounds), key=lambda x: x["rate"])
                spread = min(rnd[mode]["rate"] for rnd in rounds) / r["rate"]
                base = base or r["rate"]
                gflops = r["rate"] * flops / 1e9
                peak = peaks[min(jobs * threads, max(peaks))]
                label = f"{jobs} job(s) x {threads} thr"
                shown = f"stacked K={k}" if mode == "stacked" else mode
                print(
                    f"{label:<22} {shown:<16} {1 / r['rate']:>9.4f} {r['rate']:>9.2f} "
                    f"{gflops:>8.2f} {100 * gflops / peak:>6.1f}% {r['rate'] / base:>8.2f}x "
                    f"{r['peak_mb']:>8.0f} {100 * (1 - spread):>7.0f}%",
                    flush=True,
                )


if __name__ == "__main__":
    main()
