"""``python -m trip_exp.check_results``: are the committed results the committed code's?

Asks DVC which stages of `dvc.yaml` are out of date against `dvc.lock`, leaving out only what a
fresh clone lacks by design: the data set and HHA folders that the `data` and `hha` stages
regenerate (byte for byte) and do not commit. Any other change (code, config, params, a stage's
command) means `results/` and `dvc.lock` were not produced by the tree as it is: exit 1 with one
line naming the stale stages and the command that refreshes them. CI runs it before the tests.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

REGENERATED = ("data/twin", "data/hha")  # the data and hha stages' outputs, not committed
MISSING = ("deleted", "not in cache")


def stale_stages(repo: Path, regenerated=REGENERATED) -> dict[str, list[str]]:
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
                    if path in regenerated and state in MISSING:
                        continue
                    changes.append(f"{path} {state if isinstance(state, str) else 'changed'}")
        if changes:
            stale[stage] = changes
    return stale


def main() -> int:
    repo = Path.cwd()
    stale = stale_stages(repo)
    if not stale:
        print("results up to date: every stage of dvc.yaml matches dvc.lock (data/hha aside)")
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
