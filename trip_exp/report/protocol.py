"""The report's protocol section: the paper's setting against the runs', approach by approach.
The paper's column is the `paper` profile composed for each approach (it encodes the paper's
setting, docs/facts.md), with the rate of the authors' final run (`paper_rates.csv`); ours is
each row's own runs' params and tags, never the first row's."""

from __future__ import annotations

import csv
import functools
import math
from pathlib import Path

from trip_exp.config import PROJECT_ROOT

from .tables import Row

# The protocol rows: what a reader compares, as the config keys a run logs (no keys: a row
# of its own making, `row_settings`). The paper's column is the `paper` profile, which encodes
# the paper's setting (docs/facts.md), composed for each approach.
RATE = "Optimiser, base rate"
PROTOCOL = (  # label, the params shown, how several are joined, whether only training has it
    ("Data", ("data.name",), "", False),
    ("Input size (h x w)", ("data.input.height", "data.input.width"), " x ", False),
    ("Net width (1 = VGG16)", ("model.width",), "", False),
    ("Streams start from", ("model.init",), "", True),
    ("Starting nets", (), "", True),
    (RATE, ("optimiser.name", "optimiser.lr"), ", lr ", True),
    ("Iterations per fold", ("train.iterations",), "", True),
    ("Validation every", ("train.val_every",), "", True),
    ("Folds", ("folds.name",), "", False),
    ("Grid", (), "", False),
)
PAPER_SETTING = ("profile=paper", "grid=paper", "data=trip_dataset", "data.root=K2")
PAPER_SETTING += ("model.weights.rgb=nyud-fcn32s-color.caffemodel",)
PAPER_SETTING += ("model.weights.hha=nyud-fcn32s-hha.caffemodel",)
COMBINES = "– (trains nothing: combines other rows' nets)"
PAPER_RATES = Path(__file__).with_name("paper_rates.csv")
GROUPS = ("fusion", "modality", "model", "folds")  # the run's tags that choose its approach


# What a stream starts from where no checkpoint file is named (runs log no `model.weights.*`
# then): `model.init`'s meaning.
INIT_TEXT = {
    "twin": "the twin-pretrained net (made on first use)",
    "msra": "none (MSRA noise)",
    "weights": "none (MSRA noise: no file named)",
}


def setting_of(params: dict, key: str) -> str:
    if key in params:
        return params[key]
    if key.startswith("model.weights."):
        return INIT_TEXT.get(params.get("model.init"), "?")
    return "?"


def protocol(rows: list[Row]) -> list[dict]:
    """The paper profile's setting against the runs', approach by approach: a setting that
    is the same for every approach is one line, one that differs a line per group of
    approaches with the same values, naming them."""
    settings = [(r.title, row_settings(r)) for r in rows if r.run is not None]
    out = []
    for label, *_ in PROTOCOL:
        groups: dict[tuple[str, str], list[str]] = {}
        for title, values in settings:
            if label in values:
                groups.setdefault(values[label], []).append(title)
        for (theirs, mine), titles in groups.items():
            name = label if len(groups) == 1 else f"{label}: {', '.join(titles)}"
            out.append({"label": name, "paper": theirs, "ours": mine, "same": theirs == mine})
    return out


def row_settings(row: Row) -> dict[str, tuple[str, str]]:
    """(the paper's, ours) for every protocol line of one row: the paper profile composed for
    its approach, beside the params and tags of the runs it pools (seeds that disagree are
    joined with |)."""
    from trip_exp.approaches import get

    runs = row.seeds or [row.run]
    cfg, paper = paper_config(*(runs[0].data.tags.get(g) for g in GROUPS))
    trains = get(row.fusion).trains
    out = {}
    for label, keys, joiner, training in PROTOCOL:
        if keys and (trains or not training):
            mine = {joiner.join(setting_of(x.data.params, k) for k in keys) for x in runs}
            out[label] = (joiner.join(setting_of(paper, k) for k in keys), " | ".join(sorted(mine)))
    # A combining approach has no training settings of its own: said once, as its nets.
    if RATE in out:
        out[RATE] = (paper_rate(setting_of(paper, "optimiser.name"), row), out[RATE][1])
    out["Starting nets"] = (paper_nets(cfg, row), our_nets(runs)) if trains else (COMBINES,) * 2
    out["Grid"] = grid_texts(row)
    return out


@functools.cache
def paper_rates() -> dict[tuple[str, str], str]:
    """(fusion, modality) -> the base rate of the authors' final run ("" where not stated)."""
    lines = [x for x in PAPER_RATES.read_text().splitlines() if x and not x.startswith("#")]
    return {(r["fusion"], r["modality"]): r["lr"] for r in csv.DictReader(lines)}


def paper_rate(optimiser: str, row: Row) -> str:
    """The paper's rate for a row: its final run's (not the paper profile's grid value at our
    chosen point: the paper chose its own point per approach)."""
    rate = paper_rates().get((row.fusion, row.modality))
    if rate is None:
        return f"{optimiser}, lr not stated"
    if not rate:
        return f"{optimiser}, lr 1e-10 or 1e-12 (grid; the final run's not stated)"
    return f"{optimiser}, lr {rate} (the authors' final run)"


@functools.cache
def paper_config(*chosen: str | None) -> tuple:
    """The paper profile for one approach's `GROUPS` (those its run tagged), and its params.
    An option a run names but this checkout has not (an older store) is left to the default,
    so the protocol still shows rather than the report failing."""
    from trip_exp.config import CONF_DIR
    from trip_exp.tracking.provenance import flat_params

    from .tables import composed

    chosen = dict(zip(GROUPS, chosen, strict=True))
    groups = [f"{g}={v}" for g, v in chosen.items() if v and (CONF_DIR / g / f"{v}.yaml").is_file()]
    cfg = composed([*PAPER_SETTING, *groups])
    return cfg, flat_params(cfg)


def paper_nets(cfg, row: Row) -> str:
    """What the paper's streams started from: the registry's word for an approach that says
    (`paper_start`: TripNet's ImageNet AlexNet), else the paper profile's file per stream."""
    from trip_exp.approaches import get, start_nets

    start = getattr(get(row.fusion), "paper_start", "")
    if start:
        return start
    weights = cfg.model.get("weights") or {}
    keys = [str(getattr(k, "value", k)) for k in start_nets(cfg)]
    return ", ".join(f"{k}: {weights.get(k) or 'no file named'}" for k in keys)


def our_nets(runs) -> str:
    """The files the runs' streams started from (`tracking.fold_runs.weight_tags`), else the
    files their params name (stores from before those tags), else what `model.init` means."""
    for kind, prefix in (("tags", "weights."), ("params", "model.weights.")):
        nets = {
            f"{k.removeprefix(prefix)}: {Path(v).name}"
            for x in runs
            for k, v in getattr(x.data, kind).items()
            if k.startswith(prefix) and v not in ("", "None")
        }
        if nets:
            return ", ".join(sorted(nets))
    return INIT_TEXT.get(runs[0].data.params.get("model.init"), "?")


def grid_points(name: str) -> int:
    """How many points the paper's grid has for an approach (sweeps/grid_<name>.yaml); 0
    where it has none."""
    from omegaconf import OmegaConf

    path = PROJECT_ROOT / "sweeps" / f"grid_{name}.yaml"
    grid = OmegaConf.select(OmegaConf.load(path), "grids.paper") if path.is_file() else None
    values = OmegaConf.to_container(grid) if grid is not None else {}
    return math.prod(len(str(v).split(",")) for v in values.values()) if values else 0


def grid_texts(row: Row) -> tuple[str, str]:
    """The paper's grid and ours as run: a row whose runs are one point ran no grid, whatever
    `grid` its runs name, and says so."""
    paper = grid_points(row.fusion)
    theirs = f"{paper} points" if paper else "no grid: one point"
    if row.points > 1:
        return theirs, f"{row.points} points"
    return theirs, "not run: one point" if paper else theirs
