"""The MLflow store that made `results/`, shipped beside them so a reviewer can browse the runs
behind every table cell from a fresh clone.

    python -m trip_exp.tools.store pack --from sqlite:////abs/mlflow.db   # after `dvc repro`
    python -m trip_exp.tools.store open [--ui]                          # in any clone

`pack` copies the store's sqlite file and the artifacts a reviewer opens and the report reads
(curves, tables, figures, configs, `frame_stats.npz`) into `results/mlflow/`, leaving out the
test predictions (`predictions.npz`: the bulk, and only a combining approach's rerun reads
them) and the report runs' `report.html` (committed once, as `results/report.html`), with
artifact locations written relative to that folder. `open` makes a working copy of
the sqlite file under `.cache/` (git-ignored; MLflow writes to a store it opens) whose
runs' locations point at this clone's `results/mlflow/artifacts`, wherever the clone is (new
runs made on the copy keep their artifacts under `.cache/`), and prints the `mlflow ui`
command (`--ui` runs it) with the link to the committed experiment's runs."""

from __future__ import annotations

import argparse
import shutil
import sqlite3
import sys
from pathlib import Path

from trip_exp.config import PROJECT_ROOT
from trip_exp.tracking.fold_runs import PREDICTIONS
from trip_exp.tracking.sqlite_reader import sqlite_path

SHIPPED = PROJECT_ROOT / "results" / "mlflow"
WORK = PROJECT_ROOT / ".cache" / "mlflow-results"
HERE = "file://TRIP_EXP_SHIPPED_STORE"  # stands for results/mlflow/artifacts in the copy
# the test predictions (the bulk), and the report page, which results/report.html is already
LEFT_OUT = (PREDICTIONS, "report.html")


class StoreError(RuntimeError):
    pass


def _db(uri: str) -> Path:
    path = sqlite_path(uri)
    if path is None or not path.is_file():
        raise StoreError(f"{uri}: not a local sqlite MLflow store")
    return path


LOCATIONS = (("experiments", "artifact_location"), ("runs", "artifact_uri"))


def relocate(db: Path, old: str, new: str, where=LOCATIONS) -> None:
    """Every artifact location under `old` rewritten under `new` (experiments and runs)."""
    con = sqlite3.connect(db)
    with con:
        for table, column in where:
            con.execute(
                f"UPDATE {table} SET {column} = ? || substr({column}, ?) WHERE {column} LIKE ?",
                (new, len(old) + 1, old.replace("%", r"\%") + "%"),
            )
    con.close()


def pack(uri: str, out: Path = SHIPPED) -> dict[str, int]:
    """Copy the store into `out`; returns the bytes of the sqlite file and the artifacts."""
    src = _db(uri)
    con = sqlite3.connect(f"{src.as_uri()}?mode=ro", uri=True)
    roots = [r for (r,) in con.execute("SELECT artifact_location FROM experiments")]
    inside = f"%{(out / 'artifacts').resolve()}/%"
    if con.execute("SELECT 1 FROM runs WHERE artifact_uri LIKE ?", (inside,)).fetchone():
        con.close()  # an opened copy: packing it would delete the artifacts it reads
        raise StoreError(
            f"{uri}: its runs' artifacts are in {out} itself (a copy `open` made); "
            "pack the store the runs were made in"
        )
    if out.exists():
        shutil.rmtree(out)
    (out / "artifacts").mkdir(parents=True)
    con.execute("VACUUM INTO ?", (str(out / "mlflow.db"),))
    con.close()
    for root in roots:  # local ones; an experiment without runs may have no folder yet
        if not root.startswith(("file://", "/")):
            continue
        folder = Path(root.removeprefix("file://"))
        if folder.is_dir():
            shutil.copytree(
                folder, out / "artifacts" / folder.name, ignore=shutil.ignore_patterns(*LEFT_OUT)
            )
        relocate(out / "mlflow.db", root, f"{HERE}/{folder.name}")
    arts = sum(p.stat().st_size for p in (out / "artifacts").rglob("*") if p.is_file())
    return {"sqlite": (out / "mlflow.db").stat().st_size, "artifacts": arts}


def open_copy(shipped: Path = SHIPPED, work: Path = WORK) -> str:
    """A working copy of the shipped store pointing at this clone's artifacts; its URI."""
    if not (shipped / "mlflow.db").is_file():
        raise StoreError(f"no shipped store in {shipped}: `pack` writes it after `dvc repro`")
    work.mkdir(parents=True, exist_ok=True)
    db = work / "mlflow.db"
    shutil.copyfile(shipped / "mlflow.db", db)
    shipped_uri = (shipped / "artifacts").resolve().as_uri()
    relocate(db, HERE, shipped_uri)
    # Runs made on the copy (a report rebuilt from it) keep their artifacts beside it, not
    # in the committed folder.
    relocate(db, shipped_uri, (work / "artifacts").resolve().as_uri(), LOCATIONS[:1])
    return f"sqlite:///{db}"


def runs_page(uri: str, experiment: str = "dvc-cpu") -> str:
    """The link to the committed experiment's training runs: MLflow 3's UI opens in its GenAI
    view unless the link asks for them (`tracking.store.browse_lines`)."""
    con = sqlite3.connect(_db(uri))
    try:
        found = con.execute(
            "SELECT experiment_id FROM experiments WHERE name = ?", (experiment,)
        ).fetchone()
    finally:
        con.close()
    page = f"#/experiments/{found[0]}/runs?workflowType=machine_learning" if found else ""
    return f"http://127.0.0.1:5000/{page}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m trip_exp.tools.store",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("pack", help="copy a store into results/mlflow/")
    p.add_argument("--from", dest="uri", required=True, help="sqlite:////abs/path/mlflow.db")
    o = sub.add_parser("open", help="a working copy of results/mlflow/ for `mlflow ui`")
    o.add_argument("--ui", action="store_true", help="run the MLflow UI on it")
    args = parser.parse_args(argv)
    try:
        if args.command == "pack":
            sizes = pack(args.uri)
            mb = {k: f"{v / 2**20:.1f} MB" for k, v in sizes.items()}
            print(f"{SHIPPED}: sqlite {mb['sqlite']}, artifacts {mb['artifacts']}")
            return 0
        uri = open_copy()
    except StoreError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    command = ["mlflow", "ui", "--backend-store-uri", uri, "--workers", "1"]
    print(f"the committed runs: {' '.join(command)}\n  then {runs_page(uri)}")
    if args.ui:
        import os

        os.execvp(command[0], command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
