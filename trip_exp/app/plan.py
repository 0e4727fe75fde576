"""``dry_run=true``: what a command would run, without Hydra's output folders, without creating
or writing any MLflow store. Per job: run or skip (already finished with the same resume key),
the runs it implies (late overlay's single-modality nets, nets to pretrain) and its estimated
wall time; a sweep total at the end.

Estimates come from measured seconds per training iteration: the FINISHED fold runs of the
same approach (model, fusion, modality), profile and host in a local store (read-only), else
the figures measured for the profile on a 2-core CPU when the results were committed
(`MEASURED`)."""

from __future__ import annotations

import platform
import sys

from omegaconf import DictConfig

# Seconds per training iteration (validation included) of each approach, and per pretraining
# iteration, as `dvc repro` measured them for the committed results (channels-last and the
# fast path): 2-core CPU, two jobs side by side with 1 thread each; smoke: `+sweep=table1` and
# `+sweep=table2` one job at a time on a fresh cache. `job`: what a job costs beyond its
# training (starting, test predictions, scoring, logging), `pretrain_net` the same for one
# pretrained net (rendering its rooms), from the same runs' wall times; `twin_frame` a frame of
# the twin rendered on first use. The store's own runs
# on this host replace the rates (`measured_rate`).
MEASURED = {
    "cpu": {  # 2-core AMD EPYC (AVX2), 2026-12-18/19, the committed 3-seed `dvc repro`
        "none": 0.037,
        "early": 0.039,
        "mid": 0.067,
        "late_prop": 0.071,
        "tripnet": 0.45,  # the 2026-12-19 rerun, regions resized in the input's layout
        "pretrain": 0.035,
        "pretrain_tripnet": 0.41,  # made on demand in a 1-thread job (its stage, at 2: 0.40)
        "job": 10.0,
        "pretrain_net": 47.0,  # rendering its 270 rooms (`pretrain._frames`: 46-48 s, 2026-12-19)
        "twin_frame": 0.24,  # rendering the twin on a fresh cache (118 frames in 28.5 s)
    },
    "smoke": {  # the same machine and day
        "none": 0.025,
        "early": 0.023,
        "mid": 0.037,
        "late_prop": 0.040,
        "tripnet": 0.28,  # before the layout change: now less
        "pretrain": 0.025,
        "pretrain_tripnet": 0.28,  # as its fine-tuning
        "job": 4.0,
        "pretrain_net": 2.0,
        "twin_frame": 0.07,
    },
}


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

    name, approach = run_name(cfg), of(cfg)
    done = finished(cfg)
    if done:
        return [f"{name}: already finished as run {done} (resume=false reruns it)"], 0.0, "skip"
    lines, seconds = [], 0.0
    folds = fold_count(cfg)
    if not approach.trains:
        from trip_exp.pipeline.experiment import source_config

        sources = approach.sources(cfg.modality.name).values()
        runs = ", ".join(f"fusion={f} modality={m}" for f, m in sources)
        lines.append(f"{name}: trains nothing, combines the nets of {runs}")
        from trip_exp.tracking.provenance import config_hash

        for fusion, modality in sources:
            single = source_config(cfg, fusion, modality)
            key = run_name(single)
            if config_hash(single) in planned:
                continue
            planned.add(config_hash(single))
            if (run := finished(single)) is not None:
                lines.append(f"uses {key}: finished as run {run}")
                continue
            s = job_seconds(single, folds)
            seconds = None if s is None or seconds is None else seconds + s
            lines.append(f"first runs fusion={fusion} modality={modality}: {estimate(s)}")
        return lines, add(seconds, overhead(cfg, "job")), "run"
    s = job_seconds(cfg, folds)
    its = int(cfg.train.iterations)
    lines.append(f"{name}: {folds} fold(s) x {its} iterations, {estimate(s)}")
    if t := twin_seconds(cfg, planned):
        lines.append(t[0])
        s = add(s, t[1])
    p = pretraining_seconds(cfg, planned)
    if p:
        lines.append(p[0])
        s = None if s is None or p[1] is None else s + p[1]
    return lines, s, "run"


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
    """`MEASURED`'s cost of a job or a pretrained net beyond its training, 0 if unmeasured."""
    return MEASURED.get(cfg.profile.name, {}).get(what, 0.0)


def add(seconds: float | None, more: float) -> float | None:
    return None if seconds is None else seconds + more


def job_seconds(cfg: DictConfig, folds: int) -> float | None:
    """One job's training over its folds and its fixed cost (`overhead`)."""
    rate = seconds_per_iteration(cfg)
    return add(
        None if rate is None else rate * int(cfg.train.iterations) * folds, overhead(cfg, "job")
    )


def seconds_per_iteration(cfg: DictConfig) -> float | None:
    """Measured on this host for this approach and profile (the store's finished fold runs),
    else the committed measurement (`MEASURED`), else None."""
    from trip_exp.approaches import of

    approach = of(cfg).name
    args = (cfg.model.name, cfg.fusion.name, cfg.modality.name)
    return measured_rate(cfg, SECONDS_SQL, args, approach)


def measured_rate(cfg: DictConfig, sql: str, args: tuple, measured: str) -> float | None:
    """`sql`'s mean seconds per iteration over this profile's and host's runs in a local store
    (read-only; never creates one), else `MEASURED[profile][measured]`, else None."""
    from trip_exp.tracking.sqlite_reader import read_store
    from trip_exp.tracking.store import tracking_uri

    try:
        rows = read_store(tracking_uri(cfg), sql, (cfg.profile.name, platform.node(), *args))
    except LookupError:  # no local store yet (or a server: its runs may be other machines')
        rows = []
    if rows and rows[0][0]:
        return float(rows[0][0])
    return MEASURED.get(cfg.profile.name, {}).get(measured)


SECONDS_SQL = """
SELECT AVG(m.value / CAST(p.value AS REAL)) FROM runs r
JOIN tags lvl ON lvl.run_uuid = r.run_uuid AND lvl.key = 'level' AND lvl.value = 'fold'
JOIN tags pr ON pr.run_uuid = r.run_uuid AND pr.key = 'profile' AND pr.value = ?
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'host' AND h.value = ?
JOIN tags md ON md.run_uuid = r.run_uuid AND md.key = 'model' AND md.value = ?
JOIN tags f ON f.run_uuid = r.run_uuid AND f.key = 'fusion' AND f.value = ?
JOIN tags mo ON mo.run_uuid = r.run_uuid AND mo.key = 'modality' AND mo.value = ?
JOIN latest_metrics m ON m.run_uuid = r.run_uuid AND m.key = 'train_seconds'
JOIN tags par ON par.run_uuid = r.run_uuid AND par.key = 'mlflow.parentRunId'
JOIN params p ON p.run_uuid = par.value AND p.key = 'train.iterations'
WHERE r.status = 'FINISHED' AND r.lifecycle_stage = 'active'
"""


def pretraining_seconds(cfg: DictConfig, planned: set[str]) -> tuple[str, float | None] | None:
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
    rate = pretraining_rate(cfg)
    its = int(settings(cfg)["iterations"])
    seconds = None if rate is None else (rate * its + overhead(cfg, "pretrain_net")) * len(missing)
    return f"pretrains the {', '.join(missing)} net(s) first: {estimate(seconds)}", seconds


def pretraining_rate(cfg: DictConfig) -> float | None:
    """Seconds per pretraining iteration: this host's finished pretraining runs of the profile
    in the store (any experiment), else `MEASURED`, else None."""
    measured = "pretrain_tripnet" if cfg.model.name == "tripnet" else "pretrain"
    return measured_rate(cfg, PRETRAIN_SQL, (cfg.model.name,), measured)


PRETRAIN_SQL = """
SELECT AVG(m.value / CAST(p.value AS REAL)) FROM runs r
JOIN tags lvl ON lvl.run_uuid = r.run_uuid AND lvl.key = 'level' AND lvl.value = 'pretrain'
JOIN tags pr ON pr.run_uuid = r.run_uuid AND pr.key = 'profile' AND pr.value = ?
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'host' AND h.value = ?
LEFT JOIN tags md ON md.run_uuid = r.run_uuid AND md.key = 'model'
JOIN latest_metrics m ON m.run_uuid = r.run_uuid AND m.key = 'train_seconds'
JOIN params p ON p.run_uuid = r.run_uuid AND p.key = 'pretrain.iterations'
WHERE r.status = 'FINISHED' AND r.lifecycle_stage = 'active'
  AND COALESCE(md.value, 'fcn32s_vgg16') = ?
"""


def estimate(seconds: float | None) -> str:
    return "no measurement for this profile yet" if seconds is None else f"~{duration(seconds)}"


def duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
