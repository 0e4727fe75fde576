"""``python -m trip_exp.tools.check_results``: are the committed results the committed code's?

Asks DVC which stages of `dvc.yaml` are out of date against `dvc.lock`. Every output is
committed (the twin and its HHA too), so any change (code, config, params, data, a stage's
command) means `results/` and `dvc.lock` were not produced by the tree as it is: exit 1 with one
line naming the stale stages and the command that refreshes them. Then one line when the
running environment differs from the one recorded in `results/environment.json` (another
package version, Python or zlib): rerunning here may not give the committed bytes.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from trip_exp.tracking.environment import LOCK_FILE, cpu_note, differences

RECORD = "results/environment.json"


def stale_stages(repo: Path) -> dict[str, list[str]]:
    """Stage -> what changed, for every stage whose recorded state differs from the tree."""
    tmp = Path(repo) / ".dvc" / "tmp"
    had_tmp = tmp.exists()
    proc = subprocess.run(
        [sys.executable, "-m", "dvc", "status", "--json"],
        cwd=repo,
        capture_output=True,
        text=True,
    )
    if not had_tmp:  # DVC's lock files of this read-only check: leave the tree as it was
        shutil.rmtree(tmp, ignore_errors=True)
    if proc.returncode != 0:
        raise RuntimeError(f"dvc status failed in {repo}: {proc.stderr.strip()[-500:]}")
    status = json.loads(proc.stdout or "{}")
    stale = {}
    for stage, entries in status.items():
        changes = []
        for entry in entries:
            if isinstance(entry, str):  # "changed command", "always changed"
                changes.append(entry)
                continue
            for paths in entry.values():
                for path, state in paths.items():
                    changes.append(f"{path} {state if isinstance(state, str) else 'changed'}")
        if changes:
            stale[stage] = changes
    return stale


def environment_note(repo: Path) -> str | None:
    """One line when this environment is not the recorded one, else None."""
    record = Path(repo) / RECORD
    if not record.exists():
        return f"note: no {RECORD}: the environment that made the results is not recorded"
    found = differences(json.loads(record.read_text()))
    if not found:
        return None
    return (
        f"note: this environment differs from the one that made the results ({'; '.join(found)}); "
        f"`pip install --no-deps -r {LOCK_FILE}` installs the recorded versions"
    )


def main() -> int:
    import argparse

    argparse.ArgumentParser(
        prog="python -m trip_exp.tools.check_results",
        description="Exit 0 when every stage of dvc.yaml matches dvc.lock (results/ are the "
        "committed code's), 1 naming the stale stages; run it in the repository's root.",
    ).parse_args()
    repo = Path.cwd()
    stale = stale_stages(repo)
    if (note := environment_note(repo)) is not None:
        print(note)
    if (record := repo / RECORD).exists():
        if (note := cpu_note(json.loads(record.read_text()))) is not None:
            print(note)
    if not stale:
        print("results up to date: every stage of dvc.yaml matches dvc.lock")
        return 0
    names = ", ".join(stale)
    first = next(iter(stale.values()))[:3]
    print(
        f"error: stale results: stages {names} differ from dvc.lock ({'; '.join(first)}, ...); "
        "run `dvc repro` and commit dvc.lock, results/ and data/pretrained/",
        file=sys.stderr,
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
