"""Config checks a Hydra composition cannot make: which groups and combinations exist, and
values in range, all before any data is read or any run is created."""

from __future__ import annotations

import itertools
import os
import re
import sys
from pathlib import Path

from trip_exp.errors import UserError

from . import schema  # noqa: F401  registers the typed config groups with Hydra

PROJECT_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = PROJECT_ROOT / "conf"
CHECKED_GROUPS = ("fusion", "modality", "model", "data", "folds", "profile")


class ConfigError(UserError, ValueError):
    """A bad override or combination; the message names the key and what exists."""


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


_OVERRIDE = re.compile(r"^[+~]{0,2}(?P<group>[a-z_]+)=(?P<value>[^()]*)$")


def check_overrides(args: list[str]) -> dict[str, list[str]]:
    """Catch a misspelt group option (``fusion=erly``) among plain comma-list overrides before
    Hydra composes anything. Returns the options chosen per group (for
    `approaches.check_choices`)."""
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
    return chosen


SLURM_LAUNCHERS = ("local_slurm", "cluster")  # conf/hydra/launcher: submitit's Slurm launcher


def check_launcher(args: list[str]) -> None:
    """A Slurm launcher needs `sbatch`, and the one-node Slurm its SLURM_CONF: one line saying
    so, not submitit's traceback after Hydra started."""
    import shutil

    chosen = [a.split("=", 1)[1] for a in args if a.startswith("hydra/launcher=")]
    if not chosen or chosen[-1] not in SLURM_LAUNCHERS:
        return
    launcher = chosen[-1]
    start = "sudo scripts/local_slurm.sh start"
    if shutil.which("sbatch") is None:
        hint = f"run `{start}`" if launcher == "local_slurm" else "run it on a Slurm login node"
        raise ConfigError(f"hydra/launcher={launcher}: no `sbatch` on PATH; {hint}")
    if launcher == "local_slurm" and not os.environ.get("SLURM_CONF"):
        raise ConfigError(
            f"hydra/launcher=local_slurm: SLURM_CONF is not set; after `{start}`: "
            "export SLURM_CONF=/tmp/trip_exp-slurm/slurm.conf"
        )


# Keys an older config had (the profile used to hold its sizes): where they are now.
MOVED = {
    "profile.width": "model.width",
    "profile.input": "data.input",
    "profile.normalise": "data.normalise",
    "profile.system_metrics": "tracking.system_metrics",
}


def composition_error(err: BaseException) -> str:
    """Hydra's and OmegaConf's multi-line composition errors as one line naming the key."""
    from omegaconf.errors import OmegaConfBaseException

    chain = [err]
    while chain[-1].__cause__ is not None or chain[-1].__context__ is not None:
        chain.append(chain[-1].__cause__ or chain[-1].__context__)
    for e in chain:
        if isinstance(e, OmegaConfBaseException) and getattr(e, "full_key", None):
            message = (getattr(e, "msg", None) or str(e)).strip().splitlines()[0]
            moved = [(old, new) for old, new in MOVED.items() if e.full_key.startswith(old)]
            if moved:
                message += " ({} is now {})".format(*moved[0])
            return f"{e.full_key}: {message}"
    return " ".join(str(err).split())


def check_command_line(args: list[str], config_name: str = "config", check=None) -> list[list[str]]:
    """Compose the config once per value of every swept key (``train.iterations=5,abc``,
    the ``hydra.sweeper.params`` of a ``+sweep=`` file) before Hydra launches a job: with the
    basic launcher a bad third value would otherwise fail after two jobs ran. Type, choice and
    range errors come back as one ConfigError; options Hydra handles itself are left to it.
    `check(cfg)` runs on every composed job too (the approach rule, `approaches.check_config`).
    Returns the jobs, each as its list of overrides, in Hydra's order (none: Hydra's own)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    if any(a.startswith("-") and a not in ("-m", "--multirun") for a in args):
        return []  # --help, --cfg, -cn ...: Hydra's own
    parser = OverridesParser.create()
    plain = [a for a in args if not a.startswith("-")]
    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
            given = parser.parse_overrides(plain)
            base = compose(config_name, [_first_value(o) for o in given], return_hydra_config=True)
            params = base.hydra.sweeper.get("params") or {}
            # Like Hydra's basic sweeper: the sweep file's params first, the command line after.
            overrides = parser.parse_overrides([f"{k}={v}" for k, v in params.items()]) + given
            first = [_first_value(o) for o in overrides]
            for i, override in enumerate(overrides):
                if not override.is_sweep_override():
                    continue
                for value in override.sweep_string_iterator():
                    one = [*first[:i], f"{override.get_key_element()}={value}", *first[i + 1 :]]
                    cfg = compose(config_name, overrides=one)
                    if check is not None:
                        check(cfg)
                    CHECKS[config_name](cfg)
            CHECKS[config_name](compose(config_name, overrides=first))
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(composition_error(err)) from None
    choices = [
        [f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()]
        if o.is_sweep_override()
        else [o.input_line]
        for o in overrides
    ]
    return [list(job) for job in itertools.product(*choices)]


def _first_value(override) -> str:
    if not override.is_sweep_override():
        return override.input_line
    return f"{override.get_key_element()}={next(iter(override.sweep_string_iterator()))}"


def run_app(main) -> None:
    """Call a ``@hydra.main`` function; a config that does not compose (a misspelt key, a
    value of the wrong type, an unknown choice) ends with one line and exit code 2."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    wanted_traceback = "HYDRA_FULL_ERROR" in os.environ
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises instead of printing its own report
    try:
        main()
    except (HydraException, OmegaConfBaseException) as err:
        if wanted_traceback:
            raise
        print(f"error: {composition_error(err)}", file=sys.stderr)
        sys.exit(2)
    except Exception as err:  # submitit's: sbatch refused the jobs (its stderr is the reason)
        if type(err).__name__ != "FailedJobError" or wanted_traceback:
            raise
        reason = [line for line in str(err).splitlines() if line.strip()] or [repr(err)]
        print(f"error: Slurm refused the jobs: {reason[-1]}", file=sys.stderr)
        sys.exit(2)


def _number(cfg, key: str, low, high=None, *, integer=False, optional=False, open_low=False):
    from omegaconf import OmegaConf

    value = OmegaConf.select(cfg, key)
    if value is None and optional:
        return
    kinds = (int,) if integer else (int, float)
    bad = isinstance(value, bool) or not isinstance(value, kinds)
    if not bad:
        bad = value <= low if open_low else value < low
        bad = bad or (high is not None and value > high)
    if bad:
        kind = "an integer" if integer else "a number"
        bounds = f"> {low}" if open_low else f">= {low}"
        if high is not None:
            bounds += f" and <= {high}"
        raise ConfigError(
            f"{key} must be {kind} {bounds}{' or null' if optional else ''}, not {value!r}"
        )


def check_net_values(cfg) -> None:
    """The ranges of what every command's net and frames read (`trip_exp` and `pretrain`)."""
    for key in ("data.input.height", "data.input.width"):
        _number(cfg, key, 1, integer=True)
    _number(cfg, "train.threads", 1, integer=True, optional=True)
    for key in ("model.width", "tracking.timeout_s"):
        _number(cfg, key, 0, open_low=True)
    _number(cfg, "model.dropout", 0, 0.99)


def check_values(cfg) -> None:
    """The ranges a job needs (types and named choices are the schema's, `schema.py`), with
    one line naming the key when bad."""
    for key in ("train.iterations", "train.val_every"):
        _number(cfg, key, 1, integer=True)
    check_net_values(cfg)
    _number(cfg, "seed", 0, integer=True)
    _number(cfg, "optimiser.lr", 0, open_low=True)
    _number(cfg, "data.depth_unit_m", 0, open_low=True)
    _number(cfg, "data.depth8_unit_m", 0, open_low=True, optional=True)
    _number(cfg, "folds.val_fraction", 0, 0.9)
    device = str(cfg.train.device)
    if not re.fullmatch(r"auto|cpu|cuda(:\d+)?", device):
        raise ConfigError(f"train.device must be auto, cpu, cuda or cuda:<n>, not {device!r}")
    if "shared_dropout" in cfg.fusion:  # mid fusion's new layers
        _number(cfg, "fusion.shared_dropout", 0, 0.99)


def check_pretrain_values(cfg) -> None:
    """`check_values` for `python -m trip_exp.pretraining`: its net, frames and recipe."""
    for key in ("profile.pretrain.iterations", "profile.pretrain.val_every"):
        _number(cfg, key, 1, integer=True)
    check_net_values(cfg)
    _number(cfg, "profile.pretrain.lr", 0, open_low=True)


CHECKS = {"config": check_values, "pretrain": check_pretrain_values}
