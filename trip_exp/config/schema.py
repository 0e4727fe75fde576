"""Typed schemas of the Hydra config groups (ConfigStore), so a misspelt key, a value of the
wrong type or an unknown named choice fails when Hydra composes, before any data is read or any
run is created. ``conf/config.yaml`` starts from ``schema_config``, and an option with keys of
its own (``conf/fusion/mid.yaml``) from ``schema_<group>_<option>``; the YAML files keep the
values and their comments. Ranges are checked in `config.check_values`."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

_FUSIONS = Path(__file__).resolve().parents[2] / "conf" / "fusion"


# Every option of conf/fusion: adding a fusion is its file there (and its approach module).
Fusion = StrEnum("Fusion", {p.stem: p.stem for p in sorted(_FUSIONS.glob("*.yaml"))})


class Modality(StrEnum):
    rgb = "rgb"
    d = "d"
    hha = "hha"


class Init(StrEnum):  # how a stream's weights start
    weights = "weights"
    twin = "twin"
    msra = "msra"


class DepthFrom(StrEnum):
    hha = "hha"
    d = "d"


class FirstLayer(StrEnum):  # early fusion's conv1_1 initialisation (docs/facts.md §4)
    paper = "paper"
    code = "code"
    caffe_mean = "caffe_mean"


class JoinAt(StrEnum):
    pool5 = "pool5"
    fc6 = "fc6"


class Combine(StrEnum):
    probabilities = "probabilities"
    scores = "scores"


class LrChoice(StrEnum):
    high = "high"
    low = "low"


class Loss(StrEnum):
    sum = "sum"
    mean = "mean"


class Normalise(StrEnum):
    unit = "unit"
    caffe = "caffe"


class OnBadFrame(StrEnum):
    error = "error"
    skip = "skip"


class Stack(StrEnum):  # train.stack: the folds of an approach in one computation or not
    auto = "auto"  # on CUDA; off on CPU, where it measured no faster (benchmarks/train.py)
    folds = "folds"
    off = "off"


class Grid(StrEnum):
    paper = "paper"
    default = "default"


# --- fusion ------------------------------------------------------------------------------
@dataclass
class FusionBase:
    name: Fusion = MISSING
    # The approach's chosen point (Table I's row, the `default` grid): the optimiser's rate
    # follows it (conf/optimiser/*.yaml), so `fusion=F modality=M` is the row F-M.
    lr_choice: LrChoice = LrChoice.high


@dataclass
class EarlyFusion(FusionBase):
    init: FirstLayer = FirstLayer.paper


@dataclass
class MidFusion(FusionBase):
    at: JoinAt = JoinAt.pool5
    shared_dropout: float = 0.5


@dataclass
class LateOverlayFusion(FusionBase):
    combine: Combine = Combine.probabilities


# --- modality, model ---------------------------------------------------------------------
@dataclass
class ModalityConfig:
    name: Modality = MISSING
    channels: int = MISSING


@dataclass
class Weights:
    """Where nets start, by source: each net reads the keys it has streams for (an FCN's
    colour, HHA and depth streams; TripNet its own AlexNet), so one command line can name
    every net of a multirun."""

    rgb: str | None = None
    hha: str | None = None
    d: str | None = None
    tripnet: str | None = None


@dataclass
class FCNConfig:
    name: str = MISSING
    width: float = MISSING
    dropout: float = 0.5
    init: Init = Init.weights
    depth_from: DepthFrom = DepthFrom.hha
    weights: Weights = field(default_factory=Weights)


@dataclass
class TripNetConfig(FCNConfig):
    lr_choice: LrChoice = LrChoice.high  # its chosen point: a net of its own, its own rate
    region: float = 0.25
    overlap: float = 0.5
    crop: int = 227


# --- data, folds -------------------------------------------------------------------------
@dataclass
class Size:
    height: int = MISSING
    width: int = MISSING


@dataclass
class NetInput:
    """How frames reach the nets, for the pretraining (which has no data group)."""

    input: Size = field(default_factory=Size)
    normalise: Normalise = MISSING


@dataclass
class DataBase:
    name: str = MISSING
    root: str | None = None
    depth_unit_m: float = 0.001  # metres per unit of the 16-bit depth PNGs
    depth8_unit_m: float | None = None  # 8-bit depth PNGs: metres per unit (None: refused)
    hha_folder: str = "HHA_2"
    hha_root: str | None = None
    on_bad_frame: OnBadFrame = OnBadFrame.error
    input: Size = field(default_factory=Size)  # set by the profile
    normalise: Normalise = MISSING  # set by the profile


@dataclass
class SyntheticData(DataBase):
    cache_dir: str = MISSING
    seed: int = 0
    height: int = MISSING
    width: int = MISSING
    frames: list[int] = MISSING


@dataclass
class TripDataset(DataBase):
    """The real set: no keys beyond the common ones (its HHA is made beforehand)."""


@dataclass
class FoldsConfig:
    name: str = MISSING
    test: Any = "all"  # "all", or a list of sequence-name substrings
    val_fraction: float = 0.1
    table: str = MISSING  # the paper's table these folds make: I | II


# --- optimiser ---------------------------------------------------------------------------
@dataclass
class Rates:
    high: float = MISSING
    low: float = MISSING


@dataclass
class OptimiserBase:
    name: str = MISSING
    lr_choice: LrChoice = LrChoice.high
    lrs: Rates = field(default_factory=Rates)
    lr: float = MISSING
    weight_decay: float = 5.0e-4
    bias_lr_mult: float = 2
    final_lr_mult: float = 5
    first_lr_mult: float = 4
    shared_lr_mult: float = 2
    loss: Loss = Loss.sum


@dataclass
class Adam(OptimiserBase):
    betas: list[float] = field(default_factory=lambda: [0.9, 0.999])


@dataclass
class CaffeSGD(OptimiserBase):
    momentum: float = 0.99


# --- profile, tracking, train, the app ---------------------------------------------------
@dataclass
class TwinSize(Size):
    frames: list[int] = MISSING  # per floor: ground, 2nd, 4th, 7th


@dataclass
class Rooms:
    train: int = MISSING
    frames: int = MISSING
    val: int = MISSING
    val_frames: int = MISSING


@dataclass
class Steps:  # null: the FCNs' value
    iterations: int | None = None
    val_every: int | None = None


@dataclass
class PretrainSettings:
    seed: int = 0
    rooms: Rooms = field(default_factory=Rooms)
    iterations: int = MISSING
    val_every: int = MISSING
    lr: float = MISSING
    tripnet: Steps = field(default_factory=Steps)  # TripNet's own steps: ~20x an FCN step


@dataclass
class ProfileConfig:
    """The profile's own facts; the sizes it gives the groups are set in them (model.width,
    data.input, data.normalise, tracking.system_metrics, train.*)."""

    name: str = MISSING
    twin: TwinSize = field(default_factory=TwinSize)  # the twin the profile renders
    pretrain: PretrainSettings = field(default_factory=PretrainSettings)
    # TripNet's region size at its AlexNet's input (model.crop): AlexNet's 227 at the paper
    # profile; a profile that shrinks the frames shrinks it with them.
    tripnet_crop: int = 227


@dataclass
class TrackingConfig:
    name: str = MISSING
    uri: str | None = None
    experiment: str = MISSING  # conf/tracking: trip_exp-<profile>-<data>
    timeout_s: float = 60
    system_metrics: bool = False  # CPU, memory, GPU use of each approach run (MLflow)


@dataclass
class TrainConfig:
    iterations: int = MISSING
    val_every: int = MISSING
    device: str = "auto"  # auto | cpu | cuda | cuda:<n>
    amp: bool = False
    threads: int | None = None
    channels_last: bool = True
    fast_path: bool = True
    stack: Stack = Stack.auto


@dataclass
class ExperimentConfig:
    # Options with keys of their own are typed by their schema_<group>_<option> (register).
    fusion: Any = MISSING
    modality: ModalityConfig = field(default_factory=ModalityConfig)
    model: Any = MISSING
    data: Any = MISSING
    folds: FoldsConfig = field(default_factory=FoldsConfig)
    optimiser: Any = MISSING
    profile: ProfileConfig = field(default_factory=ProfileConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    seed: int = 0
    resume: bool = True
    dry_run: bool = False
    grid: Grid = Grid.paper
    receipt: str | None = None
    grids: dict[str, Any] | None = None  # the sweeps' grids (sweeps/grid_*.yaml)


@dataclass
class PretrainConfig:
    data: NetInput = field(default_factory=NetInput)
    fusion: Any = None  # none: a pretrained net is one stream (model=tripnet chooses it)
    modality: ModalityConfig = field(default_factory=ModalityConfig)
    model: Any = MISSING
    optimiser: Any = MISSING
    profile: ProfileConfig = field(default_factory=ProfileConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    out: str | None = None
    out_dir: str | None = None


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="schema_config", node=ExperimentConfig)
    cs.store(name="schema_pretrain", node=PretrainConfig)
    # A fusion's or model's own file names the schema that types it (`schema_<Class>`, the
    # base one for a fusion without keys of its own), so adding an approach edits no list here.
    for node in (FusionBase, EarlyFusion, MidFusion, LateOverlayFusion, FCNConfig, TripNetConfig):
        cs.store(name=f"schema_{node.__name__}", node=node)
    options = {
        "data": {"synthetic": SyntheticData, "trip_dataset": TripDataset},
        "optimiser": {"adam": Adam, "sgd_caffe": CaffeSGD},
    }
    # Not in the groups themselves, where --help would list them as options.
    for group, schemas in options.items():
        for option, node in schemas.items():
            cs.store(name=f"schema_{group}_{option}", node=node)


register()
