"""The one measured record of how long the committed pipeline takes (`docs/timing.json`): the
README and `--help` quote it, and tests/test_docs_timing.py keeps them in agreement with it.

    /usr/bin/time -v dvc repro --force 2> time.log     # in a fresh clone, nothing beside it
    python -m trip_exp.tools.timing --time-log time.log --command "dvc repro --force" \\
        --commit <the clone's commit> [--note "..."]

It records the wall time with the machine (CPU model, instruction set, kernel level, cores)
and the day, from `time -v`'s "Elapsed (wall clock) time" line."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import sys
from pathlib import Path

from trip_exp.config import PROJECT_ROOT
from trip_exp.tracking.environment import cpu, kernel_level

RECORD = PROJECT_ROOT / "docs" / "timing.json"


def duration(seconds: float) -> str:
    """51 min 47 s (the README's wording)."""
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes} min {secs} s" if minutes else f"{secs} s"


def wall_seconds(log: str) -> float:
    """`time -v`'s elapsed wall clock ("h:mm:ss" or "m:ss.ss") in seconds."""
    found = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", log)
    if not found:
        raise ValueError("no 'Elapsed (wall clock) time' line: give `/usr/bin/time -v`'s output")
    parts = [float(p) for p in found[1].split(":")]
    return sum(p * 60**i for i, p in enumerate(reversed(parts)))


def params() -> dict:
    """`params.yaml`, what the timed `dvc repro` ran with ({} when it cannot be read)."""
    import yaml

    try:
        loaded = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return {}
    return loaded if isinstance(loaded, dict) else {}


def seed_count(seeds) -> int | None:
    """How many seeds a Hydra sweep list (`0,1,2,3,4`) or a single seed names."""
    if seeds is None:
        return None
    return len([s for s in str(seeds).split(",") if s.strip()])


def load(path: Path = RECORD) -> dict:
    return json.loads(Path(path).read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.tools.timing",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--time-log", required=True, type=Path)
    parser.add_argument("--command", required=True, help="what was timed")
    parser.add_argument("--commit", required=True, help="the commit the clone was at")
    parser.add_argument("--note", default="", help="what ran beside it, how the clone was made")
    parser.add_argument(
        "--kernels", default=None, help="the level it ran at (default: params.yaml's kernels)"
    )
    args = parser.parse_args(argv)
    try:
        seconds = wall_seconds(args.time_log.read_text())
    except (OSError, ValueError) as err:
        print(f"error: {args.time_log}: {err}", file=sys.stderr)
        return 2
    machine = cpu()
    record = {
        "command": args.command,
        "seconds": round(seconds, 1),
        "duration": duration(seconds),
        "cpu": machine["model"],
        "isa": machine["isa"],
        "kernels": args.kernels or params().get("kernels") or kernel_level(),
        "seeds": seed_count(params().get("seeds")),
        "cores": os.cpu_count(),
        "date": datetime.date.today().isoformat(),
        "commit": args.commit,
        "note": args.note,
    }
    RECORD.write_text(json.dumps(record, indent=1) + "\n")
    print(f"{RECORD}: {record['duration']} on a {record['cores']}-core {record['cpu']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
