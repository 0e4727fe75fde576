"""Config checks a Hydra composition cannot make: which groups and combinations exist, and
values in range, all before any data is read or any run is created."""

from __future__ import annotations

import re
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = PROJECT_ROOT / "conf"
CHECKED_GROUPS = ("fusion", "modality", "model", "data", "folds", "profile")


class ConfigError(ValueError):
    """A bad override or combination; the message names the key and what exists."""


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def approaches() -> str:
    """The valid fusion/modality pairs, as the user would type them."""
    fusions = "|".join(f for f in options("fusion") if f != "none")
    seconds = "|".join(m for m in options("modality") if m != "rgb")
    return (
        f"fusion=none modality={'|'.join(options('modality'))}; fusion={fusions} modality={seconds}"
    )


def check_approach(fusion: str, modality: str, model: str = "fcn32s_vgg16") -> None:
    if model == "tripnet" and (fusion, modality) != ("none", "rgb"):
        raise ConfigError(
            f"model=tripnet classifies colour regions only: it takes fusion=none modality=rgb, "
            f"not fusion={fusion} modality={modality}"
        )
    if fusion != "none" and modality == "rgb":
        raise ConfigError(
            f"fusion={fusion} modality=rgb does not exist: a fusion's first stream is colour, "
            f"so its modality is the second stream; approaches: {approaches()}"
        )


_OVERRIDE = re.compile(r"^[+~]{0,2}(?P<group>[a-z_]+)=(?P<value>[^()]*)$")


def check_overrides(args: list[str]) -> None:
    """Catch a misspelt group option (``fusion=erly``) and an impossible fusion/modality pair
    among plain comma-list overrides before Hydra composes anything."""
    chosen: dict[str, list[str]] = {}
    for arg in args:
        m = _OVERRIDE.match(arg)
        if not m or m["group"] not in CHECKED_GROUPS:
            continue
        values = [v.strip() for v in m["value"].split(",") if v.strip()]
        known = options(m["group"])
        for v in values:
            if v not in known:
                raise ConfigError(f"unknown {m['group']} {v!r}; choose from: {', '.join(known)}")
        chosen[m["group"]] = values
    for model in chosen.get("model", ["fcn32s_vgg16"]):
        # TripNet's config picks fusion=none modality=rgb itself.
        implied = ["none"] if model == "tripnet" else [None]
        for fusion in chosen.get("fusion", implied):
            for modality in chosen.get("modality", ["rgb"] if model == "tripnet" else [None]):
                if fusion is not None and modality is not None:
                    check_approach(fusion, modality, model)


def _integer(cfg, key: str, low: int, optional: bool = False) -> None:
    from omegaconf import OmegaConf

    value = OmegaConf.select(cfg, key)
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        allowed = f"an integer >= {low}" + (" or null" if optional else "")
        raise ConfigError(f"{key} must be {allowed}, not {value!r}")


def check_values(cfg) -> None:
    """The numbers and named choices a job needs, with one line naming the key when bad."""
    _integer(cfg, "train.iterations", 1)
    _integer(cfg, "train.val_every", 1)
    _integer(cfg, "train.threads", 1, optional=True)
    _integer(cfg, "seed", 0)
    combine = cfg.fusion.get("combine")
    if cfg.fusion.name == "late_overlay" and combine not in ("probabilities", "scores"):
        raise ConfigError(f"fusion.combine must be probabilities or scores, not {combine!r}")
