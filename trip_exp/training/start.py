"""Where an approach's streams start (`model.init`): the checkpoint files named in
`model.weights`, the profile's twin-pretrained nets (made on first use), or none."""

from __future__ import annotations

from omegaconf import DictConfig

INITS = ("weights", "twin", "msra")


def start_weights(cfg: DictConfig) -> dict:
    """The checkpoint files the streams start from, by `model.init`: the files named in
    `model.weights` (weights), the profile's twin-pretrained nets, made on first use (twin),
    or none (msra)."""
    init = cfg.model.get("init", "weights")
    if cfg.model.name != "fcn32s_vgg16":  # FCN-32s checkpoints fit FCN-32s streams only
        return {}
    if init not in INITS:
        raise ValueError(f"model.init must be one of {', '.join(INITS)}, not {init!r}")
    files = {k: v for k, v in dict(cfg.model.get("weights") or {}).items() if v}
    if files and init != "weights":
        keys = ", ".join(f"model.weights.{k}" for k in files)
        raise ValueError(
            f"{keys} set, but model.init={init} does not read them: add model.init=weights"
        )
    if init == "msra":
        return {}
    if init == "twin":
        from trip_exp.pretraining.pretrain import ensure

        return ensure(cfg)
    return dict(cfg.model.weights or {})
