"""``dry_run=true``: what a command would run, without Hydra's output folders, without creating
or writing any MLflow store. Per job: run or skip (already finished with the same resume key),
the runs it implies (late overlay's single-modality nets, nets to pretrain) and its estimated
wall time; a sweep total at the end.

Estimates come from measured seconds per training iteration: the FINISHED fold runs of the
same approach (model, fusion, modality), profile and host in a local store (read-only), else
the profile's rates in `rates.json` (written by `python -m trip_exp.tools.rates`, which reads
a store through the same queries, `fold_rates` and `pretrain_rates`). An approach or model the
file has no rate for is assumed as slow as the slowest it has, and the plan says so."""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

from omegaconf import DictConfig

RATES_FILE = Path(__file__).with_name("rates.json")
# Pretraining runs made before TripNet had its own net carry no model tag: they are FCN-32s'.
UNTAGGED_MODEL = "fcn32s_vgg16"
SECTION_WORDS = {"train": "training", "pretrain": "pretraining"}


def profile_rates(profile: str) -> dict:
    """The profile's entry of `RATES_FILE` (`{}` for a profile never measured); read on each
    call, so a file rewritten by the rates command is what the next plan uses."""
    return json.loads(RATES_FILE.read_text())["profiles"].get(profile, {})


def by_name(profile: str) -> dict[str, float]:
    """The profile's training rates and overheads by name (approach, or `job`...)."""
    rates = profile_rates(profile)
    return {n: e["seconds"] for s in ("train", "overhead") for n, e in rates.get(s, {}).items()}


# The file's rates as imported, for callers that index them by profile and name.
MEASURED = {p: by_name(p) for p in json.loads(RATES_FILE.read_text())["profiles"]}


def known(profile: str, section: str, name: str) -> tuple[float | None, str | None]:
    """(seconds per iteration, note) from the file: `name`'s rate in `section` (`train`: by
    approach, `pretrain`: by model), else the section's slowest with a note saying so, else
    (None, None) where the profile has no rate at all."""
    entries = profile_rates(profile).get(section, {})
    if name in entries:
        return float(entries[name]["seconds"]), None
    if not entries:
        return None, None
    # An approach nobody measured yet: rather too long an estimate than too short.
    slowest = max(entries, key=lambda n: entries[n]["seconds"])
    rate = float(entries[slowest]["seconds"])
    return rate, (
        f"no measured {SECTION_WORDS[section]} rate for {name} ({profile} profile), assumed the "
        f"slowest known: {slowest}'s {rate:g} s per iteration "
        "(`python -m trip_exp.tools.rates` measures it)"
    )


def show(jobs: list[list[str]]) -> None:
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR

    total, counts = 0.0, {"run": 0, "skip": 0}
    unknown = False
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        configs = [(job, compose("config", overrides=job)) for job in jobs]
    from trip_exp.tracking.provenance import config_hash

    # A run one job implies (late overlay's single-modality nets) and another job of the sweep
    # runs, or several jobs imply, is counted once: by config hash.
    planned: set[str] = {config_hash(cfg) for _, cfg in configs}
    for job, cfg in configs:
        lines, seconds, verdict = job_plan(cfg, planned)
        counts[verdict] += 1
        if seconds is None:
            unknown = True
        else:
            total += seconds
        shown = [o for o in job if o.split("=")[0] not in ("dry_run", "tracking.uri")]
        print(f"{verdict:<5}{' '.join(shown) or '(defaults)'}")
        for line in lines:
            print(f"       {line}")
    what = ", ".join(f"{n} to {k}" for k, n in counts.items() if n)
    estimate = "time unknown" if unknown and not total else f"about {duration(total)}"
    if unknown and total:
        estimate += " plus the jobs without a measurement"
    print(
        f"dry run: {len(jobs)} job(s), {what}; {estimate} one job at a time on this machine "
        "(a launcher with n parallel jobs divides this by up to n); nothing was written"
    )


def job_plan(cfg: DictConfig, planned: set[str]) -> tuple[list[str], float | None, str]:
    """(lines to print, estimated seconds or None, 'run' | 'skip')."""
    from trip_exp.approaches import of, run_name
    from trip_exp.tracking.runs import finished_line

    name = run_name(cfg)
    done = finished(cfg)
    if done:
        return [finished_line(name, done)], 0.0, "skip"
    folds, kept = fold_count(cfg), continued_lines(cfg, name)
    folds -= kept[1]
    if not of(cfg).trains:
        lines, seconds = combining_plan(cfg, name, folds, planned)
        return lines, add(seconds, overhead(cfg, "job")), "run"
    s, note = job_seconds(cfg, folds)
    its = int(cfg.train.iterations)
    lines = [*kept[0], f"{name}: {folds} fold(s) x {its} iterations, {estimate(s)}", *noted(note)]
    if t := twin_seconds(cfg, planned):
        lines.append(t[0])
        s = add(s, t[1])
    p = pretraining_seconds(cfg, planned)
    if p:
        lines += p[0]
        s = None if s is None or p[1] is None else s + p[1]
    return lines, s, "run"


def combining_plan(
    cfg: DictConfig, name: str, folds: int, planned: set[str]
) -> tuple[list[str], float | None]:
    """A combining approach's lines and seconds: the source runs no job of the sweep runs and
    the store has not finished."""
    from trip_exp.approaches import of, run_name
    from trip_exp.pipeline.approach import source_config
    from trip_exp.tracking.provenance import config_hash

    sources = of(cfg).sources(cfg.modality.name).values()
    runs = ", ".join(f"fusion={f} modality={m}" for f, m in sources)
    lines, seconds = [f"{name}: trains nothing, combines the nets of {runs}"], 0.0
    for fusion, modality in sources:
        single = source_config(cfg, fusion, modality)
        if config_hash(single) in planned:
            continue
        planned.add(config_hash(single))
        if (run := finished(single)) is not None:
            lines.append(f"uses {run_name(single)}: finished as run {run}")
            continue
        s, note = job_seconds(single, folds)
        seconds = None if s is None or seconds is None else seconds + s
        lines += [f"first runs fusion={fusion} modality={modality}: {estimate(s)}", *noted(note)]
    return lines, seconds


def noted(note: str | None) -> list[str]:
    return [] if note is None else [note]


def twin_seconds(cfg: DictConfig, planned: set[str]) -> tuple[str, float] | None:
    """The synthetic twin a job would render first (not in the cache yet), once per sweep."""
    from trip_exp.data import existing_root

    if cfg.data.name != "synthetic" or existing_root(cfg.data) is not None:
        return None
    d = cfg.data
    key = f"twin {d.seed} {d.height}x{d.width} {list(d.frames)} {d.cache_dir}"
    if key in planned:
        return None
    planned.add(key)
    frames = sum(int(n) for n in d.frames)
    seconds = overhead(cfg, "twin_frame") * frames
    return f"renders the twin first ({frames} frames): {estimate(seconds)}", seconds


def finished(cfg: DictConfig) -> str | None:
    """The run id of the FINISHED approach run with this resume key; never creates a store."""
    from trip_exp.tracking.runs import already_finished
    from trip_exp.tracking.store import tracking_failure, tracking_uri

    if not cfg.resume:
        return None
    uri = tracking_uri(cfg)
    try:
        found = already_finished(cfg, create=False)
    except Exception as err:  # a server that does not answer: say so, plan as if new
        if (failure := tracking_failure(err, uri)) is None:
            raise
        print(f"warning: {failure}; planning every job as new", file=sys.stderr)
        return None
    return None if found is None else found[0]


def continued_lines(cfg: DictConfig, name: str) -> tuple[list[str], int]:
    """What a job that continues a stopped run says, and how many folds it keeps."""
    from trip_exp.tracking.runs import continued

    if (found := continued(cfg)) is None:
        return [], 0
    run_id, status, kept = found
    keeps = f"keeps fold(s) {', '.join(kept)}" if kept else "keeps no fold"
    return [f"{name}: continues run {run_id[:8]}, which ended {status}; {keeps}"], len(kept)


def fold_count(cfg: DictConfig) -> int:
    from trip_exp.data import existing_root, make_folds
    from trip_exp.data.layout import discover

    if cfg.folds.test != "all":
        return len(cfg.folds.test)
    root = existing_root(cfg.data)
    if root is None:  # the twin: one fold per floor
        return len(cfg.data.get("frames") or []) or 4
    return len(make_folds(discover(root, cfg.data.get("hha_root")), "all", 0.1, 0))


def overhead(cfg: DictConfig, what: str) -> float:
    """The file's cost of a job, a pretrained net or a twin frame beyond its training, 0 if
    unmeasured."""
    entry = profile_rates(cfg.profile.name).get("overhead", {}).get(what)
    return 0.0 if entry is None else float(entry["seconds"])


def add(seconds: float | None, more: float) -> float | None:
    return None if seconds is None else seconds + more


def job_seconds(cfg: DictConfig, folds: int) -> tuple[float | None, str | None]:
    """One job's training over its folds and its fixed cost (`overhead`), and the note of an
    assumed rate."""
    rate, note = seconds_per_iteration(cfg)
    its = int(cfg.train.iterations)
    return add(None if rate is None else rate * its * folds, overhead(cfg, "job")), note


def seconds_per_iteration(cfg: DictConfig) -> tuple[float | None, str | None]:
    """Measured on this host for this approach and profile (the store's finished fold runs),
    else the file's rate of the approach (`known`)."""
    from trip_exp.approaches import of

    found = store_rate(cfg, fold_rates, (cfg.model.name, cfg.fusion.name, cfg.modality.name))
    return (found, None) if found is not None else known(cfg.profile.name, "train", of(cfg).name)


def store_rate(cfg: DictConfig, query, group) -> float | None:
    """`query`'s mean seconds per iteration of `group` over this profile's and host's runs in
    a local store (read-only; never creates one), else None."""
    from trip_exp.tracking.store import tracking_uri

    try:
        found = query(tracking_uri(cfg), cfg.profile.name, platform.node())
    except LookupError:  # no local store yet (or a server: its runs may be other machines')
        return None
    total, runs = found.get(group, (0.0, 0))
    return total / runs if runs else None


def fold_rates(uri: str, profile: str, host: str, experiment: str | None = None) -> dict:
    """(model, fusion, modality) -> (sum of seconds per iteration, fold runs) over the
    FINISHED fold runs of a local store (any experiment where None); LookupError without one."""
    from trip_exp.tracking.sqlite_reader import read_store

    rows = read_store(uri, FOLD_RATES_SQL, (profile, host, experiment, experiment))
    return {(m, f, mo): (total, n) for m, f, mo, total, n in rows if n}


def pretrain_rates(uri: str, profile: str, host: str, experiment: str | None = None) -> dict:
    """model -> (sum of seconds per iteration, runs) over the FINISHED pretraining runs."""
    from trip_exp.tracking.sqlite_reader import read_store

    rows = read_store(uri, PRETRAIN_SQL, (UNTAGGED_MODEL, profile, host, experiment, experiment))
    return {model: (total, n) for model, total, n in rows if n}


FOLD_RATES_SQL = """
SELECT md.value, f.value, mo.value, SUM(m.value / CAST(p.value AS REAL)),
       COUNT(m.value / CAST(p.value AS REAL)) FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags lvl ON lvl.run_uuid = r.run_uuid AND lvl.key = 'level' AND lvl.value = 'fold'
JOIN tags pr ON pr.run_uuid = r.run_uuid AND pr.key = 'profile' AND pr.value = ?
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'host' AND h.value = ?
JOIN tags md ON md.run_uuid = r.run_uuid AND md.key = 'model'
JOIN tags f ON f.run_uuid = r.run_uuid AND f.key = 'fusion'
JOIN tags mo ON mo.run_uuid = r.run_uuid AND mo.key = 'modality'
JOIN latest_metrics m ON m.run_uuid = r.run_uuid AND m.key = 'train_seconds'
JOIN tags par ON par.run_uuid = r.run_uuid AND par.key = 'mlflow.parentRunId'
JOIN params p ON p.run_uuid = par.value AND p.key = 'train.iterations'
WHERE r.status = 'FINISHED' AND r.lifecycle_stage = 'active' AND (? IS NULL OR e.name = ?)
GROUP BY md.value, f.value, mo.value
"""


def pretraining_seconds(
    cfg: DictConfig, planned: set[str]
) -> tuple[list[str], float | None] | None:
    """The twin-pretrained nets a job would make first (model.init=twin, not cached yet)."""
    if cfg.model.init != "twin":
        return None
    from trip_exp.approaches import start_nets
    from trip_exp.pretraining.pretrain import cache_path, net_name, settings

    sources = set(start_nets(cfg).values())
    missing = [m for m in sorted(sources) if not cache_path(cfg, m).is_file()]
    missing = [net_name(cfg, m) for m in missing]  # rgb, tripnet-rgb
    missing = [m for m in missing if f"pretrain-{m}" not in planned]
    if not missing:
        return None
    planned.update(f"pretrain-{m}" for m in missing)
    rate, note = pretraining_rate(cfg)
    its = int(settings(cfg)["iterations"])
    seconds = None if rate is None else (rate * its + overhead(cfg, "pretrain_net")) * len(missing)
    line = f"pretrains the {', '.join(missing)} net(s) first: {estimate(seconds)}"
    return [line, *noted(note)], seconds


def pretraining_rate(cfg: DictConfig) -> tuple[float | None, str | None]:
    """Seconds per pretraining iteration of the model: this host's finished pretraining runs
    of the profile in the store (any experiment), else the file's (`known`)."""
    found = store_rate(cfg, pretrain_rates, cfg.model.name)
    if found is not None:
        return found, None
    return known(cfg.profile.name, "pretrain", cfg.model.name)


PRETRAIN_SQL = """
SELECT COALESCE(md.value, ?), SUM(m.value / CAST(p.value AS REAL)),
       COUNT(m.value / CAST(p.value AS REAL)) FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags lvl ON lvl.run_uuid = r.run_uuid AND lvl.key = 'level' AND lvl.value = 'pretrain'
JOIN tags pr ON pr.run_uuid = r.run_uuid AND pr.key = 'profile' AND pr.value = ?
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'host' AND h.value = ?
LEFT JOIN tags md ON md.run_uuid = r.run_uuid AND md.key = 'model'
JOIN latest_metrics m ON m.run_uuid = r.run_uuid AND m.key = 'train_seconds'
JOIN params p ON p.run_uuid = r.run_uuid AND p.key = 'pretrain.iterations'
WHERE r.status = 'FINISHED' AND r.lifecycle_stage = 'active' AND (? IS NULL OR e.name = ?)
GROUP BY 1
"""


def estimate(seconds: float | None) -> str:
    return "no measurement for this profile yet" if seconds is None else f"~{duration(seconds)}"


def duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
