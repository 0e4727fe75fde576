"""Tables I and II as text: the paper's rows, which run fills each row (the grid point with
the lowest mean validation loss, the paper's selection), and the tables as Markdown, LaTeX
and CSV, ours beside the paper's with the difference."""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trip_exp.scoring.metrics import METRICS, UNIT_TAG

PAPER_TABLES = Path(__file__).with_name("paper_tables.csv")
HEADERS = ("Prec", "Rec", "F1", "Trip IoU", "Trip Obj Det")


@dataclass
class Row:
    table: str
    fusion: str  # the approach: a fusion, or a model of its own (`approaches.key`)
    modality: str
    paper: dict[str, float]
    run: object | None = None  # the selected mlflow Run (the first seed's, with several)
    candidates: int = 0
    ci: dict[str, tuple[float, float]] | None = None  # 95 % interval (evidence.cell_interval)
    seeds: list = field(default_factory=list)  # runs of the selected point, one per seed
    learned: bool | None = None  # F1 clearly above the trivial predictor's (evidence.learned)
    seed_f1: list = field(default_factory=list)  # each seed's F1 on its own, percent
    # Settings of the approach that differ from its registered config (`fusion.combine=max`):
    # empty for the paper's rows; a run with other settings fills a row of its own.
    variant: tuple = ()
    points: int = 0  # grid points among its runs (`select`): 1 when no grid ran

    @property
    def key(self) -> str:
        from trip_exp.approaches import approach_key

        settings = "".join(f".{k.split('.', 1)[1]}_{v}" for k, v in self.variant)
        return approach_key(self.fusion, self.modality) + settings

    @property
    def own_table(self) -> bool:
        """Whether the row is in its approach's table (Table II's colour and HHA rows are not)."""
        from trip_exp.approaches import get

        return get(self.fusion).table == self.table

    @property
    def name(self) -> str:
        """`key`, with the folds where they are not its approach's table's: unique across
        both tables, as the approach runs are named (`none-hha@ground_floor`)."""
        from trip_exp.approaches import named_apart

        folds = {table: f for f, table in folds_tables().items()}[self.table]
        return named_apart(self.key, self.fusion, self.table, folds)

    @property
    def title(self) -> str:
        """The row's label as one string, its table named where it is not its approach's."""
        text = " ".join(self.label)
        return text if self.own_table else f"{text} (Table {self.table})"

    @property
    def label(self) -> tuple[str, str]:
        from trip_exp.approaches import get

        fusion, modality = get(self.fusion).row_label(self.modality)
        if self.variant:
            modality += " (" + ", ".join(f"{k.split('.', 1)[1]}={v}" for k, v in self.variant) + ")"
        return fusion, modality

    def has_paper(self) -> bool:
        return not any(math.isnan(v) for v in self.paper.values())

    @property
    def reported(self) -> bool:
        """A paper's row as the paper ran it: only these take the bold; an exploratory row
        (other settings, an approach the paper has not) stands beside them, never instead."""
        from trip_exp.approaches import get

        return self.has_paper() and not self.variant and getattr(get(self.fusion), "in_paper", True)

    def ours(self, metric: str) -> float | None:
        """Percent; the mean over seeds when the selected point ran with several."""
        values = [logged(r, metric) for r in (self.seeds or [self.run]) if r is not None]
        if not values or any(v is None for v in values):
            return None
        return float(np.mean(values))

    def spread(self, metric: str) -> float | None:
        """Standard deviation over seeds (percent), with two or more seeds."""
        if len(self.seeds) < 2:
            return None
        return float(np.std([logged(r, metric) for r in self.seeds], ddof=1))


def percent_per_unit(run) -> float:
    """Percent per unit of a run's logged quality metrics: 1 for runs tagged `UNIT_TAG`
    percent, 100 for runs of stores from before the tag (fractions)."""
    return 1.0 if run.data.tags.get(UNIT_TAG) == "percent" else 100.0


def logged(run, key: str, default=None):
    """A run's quality metric `key`, percent whichever unit its store holds."""
    value = run.data.metrics.get(key)
    return default if value is None else value * percent_per_unit(run)


def paper_rows() -> list[Row]:
    with open(PAPER_TABLES) as f:
        return [
            Row(r["table"], r["fusion"], r["modality"], {m: float(r[m]) for m in METRICS})
            for r in csv.DictReader(f)
        ]


@functools.cache
def folds_tables() -> dict[str, str]:
    """Folds option -> the table its runs fill (`conf/folds/*.yaml`'s `table`)."""
    from omegaconf import OmegaConf

    from trip_exp.config import CONF_DIR

    return {p.stem: str(OmegaConf.load(p).table) for p in (CONF_DIR / "folds").glob("*.yaml")}


def identity(run) -> tuple[str, str, str, tuple] | None:
    """(table, approach, modality, variant) of an approach run: which row it can fill."""
    tags = run.data.tags
    table = folds_tables().get(tags.get("folds"))
    if table is None or "fusion" not in tags:
        return None
    from trip_exp.approaches import key

    approach = key(tags.get("model", ""), tags["fusion"])
    return table, approach, tags.get("modality", ""), variant(run)


def matches(row: Row, run) -> bool:
    return identity(run) == (row.table, row.fusion, row.modality, row.variant)


def variant(run) -> tuple:
    """The run's `fusion.*` settings that differ from its fusion's composed defaults, less
    those its grid sweeps (grid points are chosen among, not rows of their own)."""
    fusion = run.data.tags.get("fusion", "")
    defaults, swept = fusion_defaults(fusion)
    return tuple(
        sorted(
            (k, v)
            for k, v in run.data.params.items()
            if k.startswith("fusion.") and k in defaults and k not in swept and v != defaults[k]
        )
    )


@functools.cache
def fusion_defaults(fusion: str) -> tuple[dict[str, str], frozenset[str]]:
    """A fusion's registered settings as run params (`fusion.combine` -> "probabilities"), and
    the `fusion.*` keys its grid (sweeps/grid_<fusion>.yaml) sweeps."""
    from omegaconf import OmegaConf

    from trip_exp.approaches import get
    from trip_exp.config import CONF_DIR, PROJECT_ROOT
    from trip_exp.tracking.provenance import flat_params

    if not (CONF_DIR / "fusion" / f"{fusion}.yaml").is_file():
        return {}, frozenset()
    cfg = composed([f"fusion={fusion}", f"modality={get(fusion).modalities[0]}"])
    params = {k: v for k, v in flat_params(cfg).items() if k.startswith("fusion.")}
    grid = PROJECT_ROOT / "sweeps" / f"grid_{fusion}.yaml"
    sweep = OmegaConf.load(grid).hydra.sweeper.params if grid.is_file() else {}
    return params, frozenset(k for k in sweep if k.startswith("fusion."))


def composed(overrides: list[str]):
    """The experiment config for these overrides, also from inside a running Hydra app (a
    sweep's end), where Hydra is initialised already."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from trip_exp.config import CONF_DIR

    if GlobalHydra.instance().is_initialized():
        return compose("config", overrides)
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides)


def extra_rows(rows: list[Row], runs) -> list[Row]:
    """A row for every identity among the runs that no row of the paper has: another
    approach, or a registered one with other settings. Their paper values are NaN."""
    known = {(r.table, r.fusion, r.modality, r.variant) for r in rows}
    found = sorted({i for r in runs if (i := identity(r)) is not None} - known)
    nan = {m: math.nan for m in METRICS}
    return [Row(t, f, m, dict(nan), variant=v) for t, f, m, v in found]


# Parameters that do not make another grid point: the seed (seeds are pooled), where or how
# a run was done, and the pretraining's recipe (the starting nets' digests stand for it).
NOT_A_POINT = ("seed", "tracking.", "resume", "dry_run", "receipt", "grid", "train.threads")
NOT_A_POINT += ("train.device", "data.cache_dir", "profile.pretrain.")


def grid_point(run) -> tuple:
    """What makes a run another point: its params (less those above, and those an older run
    logged that carry nothing: the pretraining's recipe, unset checkpoints) and the digests of
    the nets its streams started from."""
    params = {
        k: v
        for k, v in run.data.params.items()
        if not k.startswith(NOT_A_POINT) and not (k.startswith("model.weights.") and v == "None")
    }
    digests = {k: v for k, v in run.data.tags.items() if k.startswith("weights_digest.")}
    return tuple(sorted((params | digests).items()))


def seed_run(runs: list):
    """One run of a grid point's seed. Two finished runs of the same point and seed are the
    same configuration run twice (resume=false, a store merged in): the row must not depend on
    which ran last or on the order the store lists them, or a rerun would take the row
    unsaid. The resume key (config, data, code and nets) then the run id are stable names for
    the same choice on every report; the DVC receipts pin the exact runs where that matters."""
    tags = ("resume_key", "config_hash")
    return min(runs, key=lambda r: (*(r.data.tags.get(t, "") for t in tags), r.info.run_id))


def point_order(point: tuple, seeds: dict) -> tuple:
    """Lowest mean validation loss first. A combining approach's loss is its sources', so its
    points that differ only in how they combine tie exactly: the registered settings (fewest
    `fusion.*` departures from them) take the tie, then the sorted settings, never time."""
    losses = [r.data.metrics.get("val_loss", math.inf) for r in seeds.values()]
    losses = [math.inf if math.isnan(x) else x for x in losses]
    fusion = next(iter(seeds.values())).data.tags.get("fusion", "")
    defaults, _ = fusion_defaults(fusion)
    departures = sum(1 for k, v in point if k in defaults and v != defaults[k])
    return float(np.mean(losses)), departures, point


def select(rows: list[Row], runs) -> None:
    """Per row, the grid point with the lowest validation loss, averaged over its seeds (one
    run per seed: `seed_run`; ties: `point_order`)."""
    for row in rows:
        mine = [r for r in runs if matches(row, r)]
        found: dict[tuple, dict[str, list]] = {}
        for r in mine:
            seed = r.data.tags.get("seed", "0")
            found.setdefault(grid_point(r), {}).setdefault(seed, []).append(r)
        points = {p: {s: seed_run(rs) for s, rs in seeds.items()} for p, seeds in found.items()}
        row.candidates, row.points = len(mine), len(points)
        best = min(points, key=lambda p: point_order(p, points[p]), default=None)
        row.seeds = [] if best is None else [points[best][k] for k in sorted(points[best])]
        row.run = (row.seeds or [None])[0]


def best_values(rows: list[Row]) -> dict[str, float]:
    """The bold: the best of ours per column among the paper's rows (`Row.reported`)."""
    best = {}
    for m in METRICS:
        values = [r.ours(m) for r in rows if r.reported and r.ours(m) is not None]
        best[m] = max(values) if values else math.nan
    return best


def sd_text(sd: float) -> str:
    """The seeds' sd to one decimal, or two where one would read 0.0 (seeds can agree on an F1
    to a few hundredths while trading precision for recall along a flat ridge of the curve)."""
    return f"{sd:.2f}" if round(sd, 1) == 0 else f"{sd:.1f}"


def cell_md(row: Row, m: str, best: dict) -> str:
    ours = row.ours(m)
    if ours is None:
        return f"missing / {row.paper[m]:.1f}" if row.has_paper() else "missing / –"
    text = f"{ours:.1f}"
    if row.reported and round(ours, 1) == round(best[m], 1):
        text = f"**{text}**"
    if row.spread(m) is not None:
        text += f" ± {sd_text(row.spread(m))}"
    if row.ci is not None:
        text += f" [{row.ci[m][0]:.1f}, {row.ci[m][1]:.1f}]"
    if not row.has_paper():
        return f"{text} / –"
    return f"{text} / {row.paper[m]:.1f} ({ours - row.paper[m]:+.1f})"


def trivial_values(rows: list[Row]) -> dict[str, float] | None:
    """The everything-is-trip predictor on the table's test floors (percent), as the runs
    logged it: the same folds for every row, so any selected run's values serve."""
    for r in rows:
        if r.run is not None and all(f"trivial_{m}" in r.run.data.metrics for m in METRICS):
            return {m: logged(r.run, f"trivial_{m}") for m in METRICS}
    return None


TRIVIAL_LABEL = ("Trivial", "everything trip")


def markdown(rows: list[Row], title: str, header: str) -> str:
    best = best_values(rows)
    lines = [f"### {title}", "", header, ""]
    lines.append("| Fusion | Modality | " + " | ".join(HEADERS) + " | MLflow run |")
    lines.append("|---|---|" + "---:|" * len(HEADERS) + "---|")
    for r in rows:
        fusion, modality = r.label
        run = f"`{r.run.info.run_name}` {r.run.info.run_id[:8]}" if r.run else "no finished run"
        cells = " | ".join(cell_md(r, m, best) for m in METRICS)
        lines.append(f"| {fusion} | {modality} | {cells} | {run} |")
    floor = trivial_values(rows)
    if floor is not None:
        cells = " | ".join(f"{floor[m]:.1f}" for m in METRICS)
        lines.append(f"| {TRIVIAL_LABEL[0]} | {TRIVIAL_LABEL[1]} | {cells} | baseline |")
    return "\n".join(lines) + "\n"


def cell_tex(row: Row, m: str, best: dict) -> str:
    ours = row.ours(m)
    paper = f"{row.paper[m]:.1f}" if row.has_paper() else "--"
    if ours is None:
        return f"-- {{\\scriptsize({paper})}}"
    text = f"{ours:.1f}"
    if row.reported and round(ours, 1) == round(best[m], 1):
        text = f"\\textbf{{{text}}}"
    if row.ci is not None:
        text += f" {{\\scriptsize[{row.ci[m][0]:.1f}, {row.ci[m][1]:.1f}]}}"
    if not row.has_paper():
        return f"{text} {{\\scriptsize(--)}}"
    diff = ours - row.paper[m]
    sign = "+" if diff >= 0 else "$-$"
    return f"{text} {{\\scriptsize({paper}, {sign}{abs(diff):.1f})}}"


def latex(rows: list[Row], caption: str, label: str) -> str:
    best = best_values(rows)
    out = [
        "% Generated by python -m trip_exp.report: ours (paper's, difference), percent.",
        "\\begin{table}[t]",
        "\\centering",
        f"\\caption{{{caption}}}",
        "\\begin{tabular}{@{}llccccc@{}}",
        "\\toprule",
        "Fusion & Modality & Prec & Rec & F1 & Trip IoU & Trip Obj Det. \\\\",
        "\\midrule",
    ]
    previous = None
    for r in rows:
        fusion, modality = r.label
        if previous is not None and fusion != previous:
            out.append("\\midrule")
        shown = fusion if fusion != previous else ""
        cells = " & ".join(cell_tex(r, m, best) for m in METRICS)
        out.append(f"{shown} & {modality} & {cells} \\\\")
        previous = fusion
    floor = trivial_values(rows)
    if floor is not None:
        cells = " & ".join(f"{floor[m]:.1f}" for m in METRICS)
        out += ["\\midrule", f"{TRIVIAL_LABEL[0]} & {TRIVIAL_LABEL[1]} & {cells} \\\\"]
    out += ["\\bottomrule", "\\end{tabular}", f"\\label{{{label}}}", "\\end{table}", ""]
    return "\n".join(out)


def csv_text(rows: list[Row]) -> str:
    head = ["table", "fusion", "modality"]
    head += [
        f"{kind}_{m}" for m in METRICS for kind in ("ours", "ci_low", "ci_high", "paper", "diff")
    ]
    head += ["val_loss", "threshold", "grid_points", "run_id", "run_name"]
    lines = [",".join(head)]
    for r in rows:
        vals = [r.table, r.fusion, r.modality]
        for m in METRICS:
            ours = r.ours(m)
            lo, hi = r.ci[m] if r.ci is not None else ("", "")
            vals += [
                "" if ours is None else f"{ours:.2f}",
                lo if lo == "" else f"{lo:.2f}",
                hi if hi == "" else f"{hi:.2f}",
                f"{r.paper[m]:.1f}" if r.has_paper() else "",
                "" if ours is None or not r.has_paper() else f"{ours - r.paper[m]:+.2f}",
            ]
        metrics = r.run.data.metrics if r.run else {}
        threshold = r.run.data.tags.get("threshold", "") if r.run else ""
        vals += [
            f"{metrics['val_loss']:.6g}" if "val_loss" in metrics else "",
            f"{float(threshold):.3f}" if threshold else "",
            str(r.candidates),
            r.run.info.run_id if r.run else "",
            r.run.info.run_name if r.run else "",
        ]
        lines.append(",".join(vals))
    floor = trivial_values(rows)
    if floor is not None:
        vals = [rows[0].table, "trivial", "all_trip"]
        vals += [x for m in METRICS for x in (f"{floor[m]:.2f}", "", "", "", "")]
        lines.append(",".join(vals + [""] * 5))
    return "\n".join(lines) + "\n"
