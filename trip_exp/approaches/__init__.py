"""The approaches of Tables I and II, one module each: its registry entry (`APPROACH`: table
label, note, the modalities it takes, whether the paper reports it) and its network. A fusion
of Table I is its `fusion` option's module (`none`, `early`, ...); a net of its own, like
TripNet, is its `model` option's. The model factory, the run names and notes, the approach
checks, the dry run and the report's rows all read the entries, so adding an approach is its
module and its config; the experiment stages and resume keys of the others depend on their own
module only (`trip_exp/result_code.py`), so they stay up to date."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path

from trip_exp.config import ConfigError

HERE = Path(__file__).parent
MODALITY_LABELS = {"rgb": "RGB", "d": "Depth", "hha": "HHA"}
PAIR_LABELS = {"d": "RGB-D", "hha": "RGB-HHA"}


@dataclass(frozen=True)
class PretrainedNet:
    """How an approach's own net is pretrained on the twin's rooms (`trip_exp.pretraining`),
    the stand-in for the net its paper started from. Approaches without one start from the
    FCN-32s nets, which the pretraining makes without the registry."""

    prefix: str  # its nets' names: `<prefix>-<modality>` (tripnet-rgb)
    modalities: tuple[str, ...]  # the modalities it is pretrained on
    model_keys: tuple[str, ...]  # the `model.*` keys its net depends on (in its cache key)
    steps: str  # its sub-block of `profile.pretrain` (its own iterations and val_every)
    build: Callable  # (cfg, n_classes) -> the net to pretrain, one score per room class
    note: str  # its run's note; "{modality}" and "{profile}" are filled in


@dataclass(frozen=True)
class Approach:
    name: str  # the module's name: a fusion option, or a model option with its own net
    label: str  # the table's first column ("Late Overl.")
    text: str  # what it is, for the run's note; "{stream}" is the second stream's name
    build: Callable  # cfg -> the network, not yet initialised
    modalities: tuple[str, ...] = ("d", "hha")  # the second stream it takes (or the only one)
    table: str = "I"  # the table its rows belong to
    in_paper: bool = True  # the paper reports it (trip_exp/report/paper_tables.csv)
    # Combines the saved test predictions of other approaches' runs instead of training:
    # role -> (fusion, modality) of the runs it reads, given the config's modality ...
    sources: Callable[[str], dict[str, tuple[str, str]]] | None = None
    # ... and (cfg, {role: probabilities}, test samples) -> its probabilities.
    combine: Callable | None = None
    fixed: dict[str, str] = field(default_factory=dict)  # groups it chooses (tripnet: fusion)
    streams: int = 2  # 1: one net on one modality; 2: colour and the modality
    pretrained: PretrainedNet | None = None  # a net of its own, pretrained its own way
    # What the paper's net started from where its profile names no file (the report's protocol).
    paper_start: str = ""

    def row_label(self, modality: str) -> tuple[str, str]:
        """The table row's two columns: ("Late Overl.", "RGB-HHA"), ("None", "Depth")."""
        names = MODALITY_LABELS if self.streams == 1 else PAIR_LABELS
        return self.label, names[modality]

    @property
    def trains(self) -> bool:
        return self.combine is None


def names() -> list[str]:
    """Every registered approach, without importing any."""
    return sorted(p.stem for p in HERE.glob("*.py") if not p.stem.startswith("__"))


def key(model: str, fusion: str) -> str:
    """The approach a (model, fusion) choice is: a model with a module here is its own
    approach (TripNet); otherwise the fusion's."""
    return model if model in names() else fusion


def get(name: str) -> Approach:
    if name not in names():
        raise ConfigError(f"no approach {name!r}; registered: {', '.join(names())}")
    return import_module(f"{__name__}.{name}").APPROACH


def of(cfg) -> Approach:
    return get(key(cfg.model.name, cfg.fusion.name))


def every() -> list[Approach]:
    return [get(n) for n in names()]


def check_approach(fusion: str, modality: str, model: str = "fcn32s_vgg16") -> None:
    approach = get(key(model, fusion))
    for group, value in approach.fixed.items():
        chosen = {"fusion": fusion, "modality": modality}[group]
        if chosen != value:
            raise ConfigError(
                f"model={model} takes {group}={value}, not {group}={chosen} "
                f"(conf/model/{model}.yaml chooses it)"
            )
    if modality not in approach.modalities:
        raise ConfigError(
            f"fusion={fusion} modality={modality} does not exist: {approach.label} takes "
            f"modality={'|'.join(approach.modalities)}"
            + ("; a fusion's first stream is colour" if modality == "rgb" else "")
        )


def check_config(cfg) -> None:
    check_approach(cfg.fusion.name, cfg.modality.name, cfg.model.name)


def check_choices(chosen: dict[str, list[str]]) -> None:
    """The approach rule over every combination of the options chosen on the command line
    (`config.check_overrides`), a group left out taking the model's fixed choice."""
    for model in chosen.get("model", ["fcn32s_vgg16"]):
        fixed = get(model).fixed if model in names() else {}
        for fusion in chosen.get("fusion", [fixed.get("fusion")]):
            for modality in chosen.get("modality", [fixed.get("modality")]):
                if fusion is not None and modality is not None:
                    check_approach(fusion, modality, model)


def approach_key(name: str, modality: str) -> str:
    """`tripnet` (an approach with its modality fixed) or `<fusion>-<modality>`: the key that
    an approach's seeds share, in MLflow and in the report."""
    approach = get(name)
    return approach.name if approach.fixed else f"{approach.name}-{modality}"


def named_apart(key: str, name: str, table: str, folds: str) -> str:
    """`key` on the folds of `table`, with the folds' name where they are not those of the
    approach's own table (Table II's colour and HHA nets: `none-rgb@ground_floor`), so no
    name is shared across tables."""
    return key if table == get(name).table else f"{key}@{folds}"


def approach_name(cfg) -> str:
    return approach_key(of(cfg).name, cfg.modality.name)


def run_name(cfg) -> str:
    """The approach run's name in MLflow (`named_apart`)."""
    return named_apart(approach_name(cfg), of(cfg).name, cfg.folds.table, cfg.folds.name)


def input_channels(cfg) -> list[int]:
    """Channels of each input stream: [modality] alone, or [3 (colour), modality]."""
    channels = int(cfg.modality.channels)
    return [channels] if of(cfg).streams == 1 else [3, channels]


INITS = ("weights", "twin", "msra")


def checkpoint_files(cfg) -> dict | None:
    """The checkpoint files the streams start from, by `model.init`: the files named in
    `model.weights` (weights), none (msra), or None for twin: the profile's twin-pretrained
    nets of the approach's model (TripNet: an AlexNet), which the pipeline makes on first
    use (`pipeline.fold.start_weights`), so that the registry does not depend on pretraining."""
    init = cfg.model.get("init", "weights")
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
        return None
    files = dict(cfg.model.weights or {})
    return {key: files.get(key) for key in start_nets(cfg)}


def start_nets(cfg) -> dict[str, str]:
    """The nets the approach's streams start from, as `model.weights` key: the modality that
    net learned. Colour streams from rgb, HHA streams from hha, depth streams from
    `model.depth_from` (hha or d; early fusion's extra first-layer filters too); TripNet from
    its own AlexNet (key tripnet, colour)."""
    from trip_exp.data.dataset import stream_modalities

    approach = of(cfg)
    modalities = stream_modalities(approach.streams, cfg.modality.name)
    if approach.name == cfg.model.name:  # a model of its own (`key`): one net, by its name
        return {approach.name: modalities[0]}
    depth = cfg.model.get("depth_from", "hha")
    return {m: m for m in (depth if m == "d" else m for m in modalities)}


def build_model(cfg, weights: dict | None = None):
    """The approach's network, its streams started from `weights` (checkpoint files by
    source; default: `checkpoint_files`). Seed torch first: new layers draw from its
    generator."""
    from trip_exp.models import initialise, initialise_whole, set_fast_path, streams

    if weights is None:
        weights = checkpoint_files(cfg)
    if weights is None:
        raise ValueError(
            "model.init=twin: the twin-pretrained nets are made by the pipeline "
            "(pipeline.fold.start_weights); pass their files"
        )
    net = of(cfg).build(cfg)
    if not streams(net):  # no FCN stream (TripNet): the whole net from its own checkpoint
        initialise_whole(net, weights)
        return net
    # Depth streams start from the HHA net (the authors' code) or from a depth net.
    if cfg.modality.name == "d":
        depth_from = cfg.model.get("depth_from", "hha")
        if depth_from not in ("hha", "d"):
            raise ValueError(f"model.depth_from must be hha or d, not {depth_from!r}")
        for _, stream in streams(net):
            if stream.conv1_1.in_channels == 1:
                stream.source = depth_from
        net.second_source = depth_from
    set_fast_path(net, bool(cfg.train.fast_path))
    initialise(net, weights, cfg.fusion.get("init"))
    return net
