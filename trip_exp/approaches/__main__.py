"""``python -m trip_exp.approaches summary [hydra overrides] [--input H W]``: one JSON line
describing the approach's network (input channels per stream, trainable parameters, and the
output shape of one forward pass on zeros)."""

from __future__ import annotations

import json
import sys

import torch
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import DictConfig

from trip_exp.config import CONF_DIR, ConfigError, check_overrides
from trip_exp.errors import USER_EXIT, UserError

from . import build_model, check_choices, check_config, checkpoint_files, input_channels

USAGE = "usage: python -m trip_exp.approaches summary [hydra overrides] [--input H W]"


def summary(cfg: DictConfig, size: tuple[int, int] | None = None) -> dict:
    check_config(cfg)
    torch.manual_seed(int(cfg.seed))
    files = checkpoint_files(cfg)  # None: twin-pretrained nets, not made for a summary
    net = build_model(cfg, {} if files is None else files).eval()
    h, w = size or (int(cfg.data.input.height), int(cfg.data.input.width))
    channels = input_channels(cfg)
    inputs = [torch.zeros(1, c, h, w) for c in channels]
    if getattr(net, "takes_depth_valid", False):
        inputs.append(torch.ones(1, h, w, dtype=torch.bool))
    with torch.no_grad():
        out = net(*inputs)
    return {
        "fusion": cfg.fusion.name,
        "modality": cfg.modality.name,
        "model": cfg.model.name,
        "input_channels": channels,
        "params_trainable": sum(p.numel() for p in net.parameters() if p.requires_grad),
        "output_shape": list(out.shape),
    }


def parse(argv: list[str]) -> tuple[list[str], tuple[int, int] | None]:
    if not argv or argv[0] != "summary":
        raise ConfigError(USAGE)
    rest, size = argv[1:], None
    if "--input" in rest:
        i = rest.index("--input")
        try:
            size = (int(rest[i + 1]), int(rest[i + 2]))
        except (IndexError, ValueError):
            raise ConfigError(f"--input takes two integers H W; {USAGE}") from None
        if min(size) < 1:
            raise ConfigError(f"--input {size[0]} {size[1]}: sizes must be positive")
        rest = rest[:i] + rest[i + 3 :]
    return rest, size


def main(argv: list[str] | None = None) -> int:
    try:
        overrides, size = parse(sys.argv[1:] if argv is None else argv)
        check_choices(check_overrides(overrides))
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("config", overrides)
        if cfg.model.get("init") == "twin":  # the architecture needs no pretraining
            cfg.model.init = "msra"
        print(json.dumps(summary(cfg, size)))
    except (UserError, HydraException) as err:
        print(f"error: {err}", file=sys.stderr)
        return USER_EXIT
    return 0


if __name__ == "__main__":
    sys.exit(main())
