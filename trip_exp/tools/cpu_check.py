"""Digests of what the pipeline computes, small enough to run under a CPU emulator, so that one
machine can check that another CPU gives the same bits at the pinned kernel level.

A result's bits differ between CPUs only where a library picks its code by the CPU it finds
(its instruction set, vendor, cache sizes): the arithmetic of one instruction sequence is the
same on every x86-64 CPU. `qemu-x86_64 -cpu Haswell` (Intel, AVX2) or `-cpu EPYC-Rome` (AMD
Zen 2) makes every library see that CPU, so running this module there and here and comparing
the digests checks each library's dispatch (`scripts/other_cpus.sh` does both). What it
cannot see: instructions whose results differ between real CPUs (`rcpps` and `rsqrtps`
approximate differently on Intel and AMD; MKL's pinned branch avoids them).

    python -m trip_exp.tools.cpu_check            # JSON: piece -> sha256 of its bytes
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import trip_exp  # noqa: F401  pins the kernels before numpy and torch load

# isort: split
import numpy as np
import torch

# every net architecture the pipeline trains (conf/approach/), a few fine-tuning steps each
APPROACHES = ("none_rgb", "early_hha", "mid_hha", "late_prop_d", "tripnet")
STEPS = 3


def sha(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = a.detach().contiguous().numpy() if isinstance(a, torch.Tensor) else np.asarray(a)
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def config(approach: str):
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR

    overrides = ["profile=cpu", f"+approach={approach}", "model.init=msra"]
    overrides += [f"train.iterations={STEPS}", f"train.val_every={STEPS}", "train.device=cpu"]
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides)


def frames(cfg, n: int = 2):
    """Random frames of the profile's input size, one input per stream."""
    from trip_exp.approaches import input_channels
    from trip_exp.data.dataset import Sample

    size = int(cfg.data.input.height), int(cfg.data.input.width)
    g = torch.Generator().manual_seed(0)
    out = []
    for i in range(n):
        target = (torch.rand(size, generator=g) > 0.9).long()
        inputs = [torch.randn(c, *size, generator=g) for c in input_channels(cfg)]
        labels = target.numpy().astype("uint8")
        out.append(Sample(("seq", str(i)), f"f{i}", inputs, target, labels, [], None))
    return out


def trained(approach: str) -> str:
    """A net's weights after `STEPS` fine-tuning steps and its predictions of two frames."""
    from trip_exp.approaches import build_model
    from trip_exp.training.loop import TrainSettings, predict, train

    cfg = config(approach)
    settings, data = TrainSettings.from_config(cfg), frames(cfg)
    torch.manual_seed(0)
    model = build_model(cfg)
    train(model, data[:1], data[1:], settings, seed=0, progress=False)
    weights = [v for _, v in sorted(model.state_dict().items())]
    return sha(*weights, *predict(model, data, settings))


def twin_and_hha() -> dict[str, str]:
    """A small frame of the twin and its HHA (numpy, OpenCV, OpenBLAS)."""
    from trip_exp.data import hha
    from trip_exp.data.twin.writer import TwinSpec, render_frame

    colour, depth, labels, *_ = render_frame(TwinSpec(height=60, width=80), floor=0, index=0)
    encoded = hha.encode(hha.fill_depth(depth), hha.kinect2_matrix(60, 80), depth)
    return {"twin frame": sha(colour, depth, labels), "hha": sha(encoded)}


def gemms() -> str:
    """MKL's GEMM at the fast path's head shapes and a large one."""
    g = torch.Generator().manual_seed(0)
    shapes = [(256, 1568, 40), (40, 1568, 256), (256, 40, 1568), (270, 5, 8), (512, 512, 512)]
    pairs = [(torch.randn(m, k, generator=g), torch.randn(k, n, generator=g)) for m, k, n in shapes]
    return sha(*(a @ b for a, b in pairs))


def mkl_branch() -> str:
    """The branch MKL ran a GEMM in, from its own log (`MKL_CBWR` says what was asked: MKL
    runs AUTO instead of a branch this CPU's vendor has not got)."""
    import os
    import re
    import tempfile

    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile("w+") as log:
        os.dup2(log.fileno(), 1)  # MKL writes its log to the C library's stdout
        try:
            with torch.backends.mkl.verbose(torch.backends.mkl.VERBOSE_ON):
                torch.ones(8, 8) @ torch.ones(8, 8)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        log.seek(0)
        found = re.search(r"CNR:([A-Z0-9_]+)", log.read())
    return found.group(1) if found else "unknown"


def digests() -> dict[str, str]:
    torch.set_num_threads(1)  # the pipeline's jobs run at one thread each
    out = {"gemm": gemms(), **twin_and_hha()}
    for approach in APPROACHES:
        out[approach] = trained(approach)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.parse_args(argv)
    from trip_exp.tracking.environment import kernel_level, mkl_path

    ran = {"kernels": kernel_level(), "mkl asked": mkl_path(), "mkl ran": mkl_branch()}
    print(json.dumps(ran | {"digests": digests()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
