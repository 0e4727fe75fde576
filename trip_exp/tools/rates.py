"""``python -m trip_exp.tools.rates``: measure the dry run's rates from a store's finished runs
and write them to `trip_exp/app/rates.json`, which the dry run (`app/plan.py`) reads.

From a local sqlite store, for one profile and host: seconds per training iteration of each
registered approach (its FINISHED fold runs, through the query the dry run asks a store itself,
`plan.fold_rates`), per pretraining iteration of each model (`plan.pretrain_rates`, experiment
`dvc-pretrain-<profile>`), and what a job and a pretrained net cost beyond their training (their
runs' wall times less their `train_seconds`). The profile's entry says when, on which CPU, from
which store and commits, and how the jobs were launched (the most runs at once, and their
`train.threads`). What the store cannot tell (the twin's rendering, an approach it has no runs
of) keeps its previous value, its `source` saying where that came from. Exit 0, or 2 with one
line when the store cannot be read or holds nothing of the profile on the host.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

from trip_exp.app.plan import RATES_FILE, UNTAGGED_MODEL, fold_rates, pretrain_rates
from trip_exp.approaches import key, names
from trip_exp.errors import USER_EXIT
from trip_exp.tracking.environment import cpu
from trip_exp.tracking.sqlite_reader import read_store

SECTIONS = ("train", "pretrain", "overhead")
CARRIED = "carried over from"
# The cpuinfo flags that choose numpy's and oneDNN's kernels; the other hundred say nothing.
SIMD = ("sse4", "ssse3", "avx", "fma", "f16c", "amx")


def value(table: str, name: str) -> str:
    return f"(SELECT value FROM {table} WHERE run_uuid = r.run_uuid AND key = '{name}')"


# A job's or pretrained net's run: its span, what it trained and how, and its training time
# (its own `train_seconds`, a pretraining's, plus its FINISHED fold runs', an approach's).
# A run reopened after a stop spans both attempts: not a job's cost.
RUNS_SQL = f"""
SELECT r.start_time, r.end_time, {value("tags", "model")}, {value("tags", "fusion")},
  {value("params", "train.threads")}, {value("tags", "mlflow.source.git.commit")},
  {value("tags", "host.cpu.model")}, {value("tags", "host.cpu.isa")},
  COALESCE((SELECT value FROM latest_metrics WHERE run_uuid = r.run_uuid
            AND key = 'train_seconds'), 0)
  + (SELECT COALESCE(SUM(m.value), 0) FROM tags c
     JOIN runs cr ON cr.run_uuid = c.run_uuid AND cr.status = 'FINISHED'
     JOIN latest_metrics m ON m.run_uuid = c.run_uuid AND m.key = 'train_seconds'
     WHERE c.key = 'mlflow.parentRunId' AND c.value = r.run_uuid)
FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags lvl ON lvl.run_uuid = r.run_uuid AND lvl.key = 'level' AND lvl.value = ?
JOIN tags pr ON pr.run_uuid = r.run_uuid AND pr.key = 'profile' AND pr.value = ?
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'host' AND h.value = ?
WHERE e.name = ? AND r.status = 'FINISHED' AND r.lifecycle_stage = 'active'
  AND r.end_time IS NOT NULL AND COALESCE({value("tags", "attempts")}, '1') = '1'
"""
COLUMNS = ("start", "end", "model", "fusion", "threads", "commit", "cpu_model", "isa", "training")


def runs(uri: str, experiment: str, level: str, args) -> list[dict]:
    rows = read_store(uri, RUNS_SQL, (level, args.profile, args.host, experiment))
    return [dict(zip(COLUMNS, row, strict=True)) for row in rows]


def at_once(group: list[dict], among: list[dict]) -> int:
    """The most runs of `among` running at one moment while one of `group` ran (the moment
    is always some run's start)."""

    def running(t: int) -> int:
        return sum(o["start"] <= t < o["end"] for o in among)

    return max(
        running(t)
        for g in group
        for t in [g["start"], *(o["start"] for o in among if g["start"] <= o["start"] < g["end"])]
    )


def launch(group: list[dict], among: list[dict]) -> str:
    """How `group`'s runs were launched: "2 jobs x 1 thread"; the threads where runs log them."""
    if not group:  # fold runs whose jobs all spanned a stop: how they ran is not known
        return "unknown"
    jobs = at_once(group, among)
    text = f"{jobs} job{'s' if jobs > 1 else ''}"
    threads = sorted({r["threads"] for r in group if r["threads"] is not None})
    if not threads:
        return f"{text} at a time"
    if threads == ["None"]:
        return f"{text} x torch's default threads"
    many = len(threads) > 1 or threads[0] != "1"
    return f"{text} x {'/'.join(threads)} thread{'s' if many else ''}"


def entry(seconds: float, count: int, how: str, header: str) -> dict:
    made = {"seconds": float(f"{seconds:.3g}"), "source": "measured", "runs": count}
    return made if how == header else made | {"launch": how}


def train_entries(uri: str, args, jobs: list[dict], header: str) -> dict:
    """Seconds per training iteration by approach, over its modalities' fold runs."""
    sums: dict[str, tuple[float, int]] = {}
    for (model, fusion, _), (total, n) in fold_rates(
        uri, args.profile, args.host, args.experiment
    ).items():
        name = key(model, fusion)
        if name in names():  # a removed approach's runs measure nothing the plan asks
            had = sums.get(name, (0.0, 0))
            sums[name] = (had[0] + total, had[1] + n)
    out = {}
    for name, (total, n) in sorted(sums.items()):
        own = [r for r in jobs if key(r["model"], r["fusion"]) == name] or jobs
        out[name] = entry(total / n, n, launch(own, jobs), header)
    return out


def pretrain_entries(uri: str, args, nets: list[dict], header: str) -> dict:
    """Seconds per pretraining iteration by model."""
    out = {}
    found = pretrain_rates(uri, args.profile, args.host, args.pretrain_experiment)
    for model, (total, n) in sorted(found.items()):
        own = [r for r in nets if (r["model"] or UNTAGGED_MODEL) == model] or nets
        out[model] = entry(total / n, n, launch(own, nets), header)
    return out


def overhead_entries(jobs: list[dict], nets: list[dict], header: str) -> dict:
    """What a job and a pretrained net cost beyond their training, from their wall times."""
    out = {}
    for what, group in (("job", jobs), ("pretrain_net", nets)):
        # A run's clock and its training's can disagree by a little; one that says it
        # trained longer than it ran measures nothing.
        spans = [(r["end"] - r["start"]) / 1000 - r["training"] for r in group]
        spans = [s for s in spans if s >= 0]
        if spans:
            out[what] = entry(sum(spans) / len(spans), len(spans), launch(group, group), header)
    return out


def days(times_ms: list[int]) -> str:
    """`2026-12-18`, `2026-12-18/19`, or `2026-12-31/2027-01-01`: the runs' days (UTC)."""
    dates = sorted({datetime.fromtimestamp(t / 1000, timezone.utc).date() for t in times_ms})
    first, last = dates[0], dates[-1]
    if first == last:
        return first.isoformat()
    if (first.year, first.month) == (last.year, last.month):
        return f"{first.isoformat()}/{last.day:02d}"
    return f"{first.isoformat()}/{last.isoformat()}"


def simd_flags() -> list[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    line = next((ln for ln in text.splitlines() if ln.split(":")[0].strip() == "flags"), "")
    flags = line.partition(":")[2].split()
    return sorted(f for f in flags if f.startswith(SIMD))


def cpu_of(host: str, jobs: list[dict]) -> dict:
    """The measured machine's CPU: this one's where the runs are this host's, else what the
    runs recorded (their `host.cpu.*` tags)."""
    if host == platform.node():
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
        return cpu() | {"cores": cores or os.cpu_count(), "flags": simd_flags()}
    seen = {(r["cpu_model"], r["isa"]) for r in jobs if r["cpu_model"]}
    if len(seen) != 1:
        return {
            "model": "unknown" if not seen else "several: " + ", ".join(sorted(m for m, _ in seen))
        }
    model, isa = seen.pop()
    return {"model": model, "isa": isa}


def cpu_text(record: dict | None) -> str:
    """`2-core AMD EPYC (avx2)`."""
    record = record or {}
    cores = f"{record['cores']}-core " if record.get("cores") else ""
    isa = f" ({record['isa']})" if record.get("isa") else ""
    return f"{cores}{record.get('model', 'an unknown CPU')}{isa}"


def measure(uri: str, args) -> dict | None:
    """The profile's new entry, None when the store has nothing of it on the host."""
    jobs = runs(uri, args.experiment, "approach", args)
    nets = runs(uri, args.pretrain_experiment, "pretrain", args)
    if not jobs and not nets:
        return None
    header = launch(jobs, jobs) if jobs else launch(nets, nets)
    measured = {
        "date": days([r["end"] for r in jobs + nets]),
        "cpu": cpu_of(args.host, jobs),
        "host": args.host,
        "store": uri,
        "experiments": [args.experiment, args.pretrain_experiment],
        "commits": sorted({r["commit"] for r in jobs + nets if r["commit"]}),
        "launch": header,
        "train": train_entries(uri, args, jobs, header),
        "pretrain": pretrain_entries(uri, args, nets, header),
        "overhead": overhead_entries(jobs, nets, header),
    }
    return measured if any(measured[s] for s in SECTIONS) else None


def carried_over(old: dict, new: dict) -> list[str]:
    """Put into `new` every entry of `old` it has no value for, saying where it came from;
    the names dropped (approaches no longer registered)."""
    dropped = []
    for section in SECTIONS:
        for name, was in old.get(section, {}).items():
            if name in new[section]:
                continue
            if section == "train" and name not in names():
                dropped.append(name)
                continue
            kept = dict(was)
            if not kept["source"].startswith(CARRIED):  # measured then: say when and where
                how = kept.get("launch") or old.get("launch")
                kept["source"] = f"{CARRIED} {old.get('date')}, {cpu_text(old.get('cpu'))}, {how}"
            new[section][name] = kept
    return dropped


def parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.tools.rates",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="a local sqlite MLflow store (default: $MLFLOW_TRACKING_URI, else ./mlflow.db)",
    )
    parser.add_argument("--profile", default="cpu", help="the profile to measure (default: cpu)")
    parser.add_argument(
        "--experiment",
        default=None,
        help="the experiment of the fold runs (default: dvc-<profile>, what dvc repro logs to)",
    )
    parser.add_argument(
        "--pretrain-experiment",
        default=None,
        help="the experiment of the pretraining runs (default: dvc-pretrain-<profile>)",
    )
    parser.add_argument(
        "--host",
        default=platform.node(),
        help="whose runs (default: this machine's, whose CPU the file then records)",
    )
    parser.add_argument(
        "--out", type=Path, default=RATES_FILE, help=f"the file to rewrite (default: {RATES_FILE})"
    )
    args = parser.parse_args(argv)
    args.experiment = args.experiment or f"dvc-{args.profile}"
    args.pretrain_experiment = args.pretrain_experiment or f"dvc-pretrain-{args.profile}"
    return args


def main(argv: list[str] | None = None) -> int:
    from trip_exp.tracking.store import default_uri

    args = parse(argv)
    uri = args.tracking_uri or default_uri()
    try:
        new = measure(uri, args)
    except LookupError as err:
        print(f"error: cannot read {uri} as a local sqlite MLflow store ({err})", file=sys.stderr)
        return USER_EXIT
    if new is None:
        print(
            f"error: {uri} has no FINISHED runs of profile {args.profile} on host {args.host} "
            f"in experiments {args.experiment}, {args.pretrain_experiment}: nothing to measure",
            file=sys.stderr,
        )
        return USER_EXIT
    previous = args.out if args.out.is_file() else RATES_FILE
    data = json.loads(previous.read_text())
    dropped = carried_over(data["profiles"].get(args.profile, {}), new)
    data["profiles"][args.profile] = new
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    for section in SECTIONS:
        for name, made in new[section].items():
            print(f"{section} {name}: {made['seconds']:g} s, {made['source']}")
    for name in dropped:
        print(f"dropped train {name}: no registered approach has that name")
    on = cpu_text(new["cpu"])
    print(f"{args.out}: the {args.profile} profile's rates, measured {new['date']} on {on}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
