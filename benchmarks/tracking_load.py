"""Load on the tracking store: the run tree of the paper's full Table I grid (68 grid points of
the 11 approaches, each an approach run and 4 fold runs: 340 runs, with the params, tags,
metrics and loss histories a real job logs, no training), created by N parallel clients
through `trip_exp.tracking.runs.Tracker`, against

- `sqlite`: the default local store (one file, `sqlite:///…/mlflow.db`);
- `postgres`: the shared server of scripts/mlflow_server.sh (PostgreSQL, served artifacts,
  basic auth with its login cache), started here in a throwaway folder.

For each store and client count it prints the seconds, runs/s, the jobs that raised, and
what a check of the store finds afterwards: runs lost, duplicated, or not FINISHED.

    python benchmarks/tracking_load.py [--clients 1,4,16] [--stores sqlite,postgres]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import queue
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trip_exp.config import PROJECT_ROOT
from trip_exp.tracking.runs import TRAIN_LOSS, VAL_LOSS

# Table I's grid (conf/sweep/grid_*.yaml): grid points per approach.
GRID = {"none-rgb": 4, "none-d": 4, "none-hha": 4, "early-d": 4, "early-hha": 4}
GRID |= {"mid-d": 16, "mid-hha": 16, "late_prop-d": 4, "late_prop-hha": 4}
GRID |= {"late_overlay-d": 4, "late_overlay-hha": 4}
FOLDS = ("groundfloorCarPark", "2ndFloorCarPark", "4thFloorApartments", "7thFloorApartments")
METRIC_NAMES = ("precision", "recall", "f1", "trip_iou", "trip_obj_det")
VALIDATIONS = 50  # 5000 iterations, validated every 100 (the paper profile)


def jobs() -> list[tuple[str, int]]:
    return [(name, point) for name, n in GRID.items() for point in range(n)]


def approach_tags(name: str, point: int) -> dict[str, str]:
    """About as many tags as `provenance_tags` gives a real run."""
    fusion, modality = name.split("-")
    tags = {"level": "approach", "fusion": fusion, "modality": modality, "point": str(point)}
    tags |= {"resume_key": secrets.token_hex(8), "config_hash": secrets.token_hex(8)}
    tags |= {f"version.lib{i}": "1.0" for i in range(6)}
    tags |= {f"provenance{i}": secrets.token_hex(16) for i in range(12)}
    return tags


def params(n: int, prefix: str) -> dict[str, str]:
    return {f"{prefix}.key{i}": f"value-{i}" for i in range(n)}


def one_job(tracker, name: str, point: int) -> None:
    tags = approach_tags(name, point)
    with tracker.run(name, tags) as run_id:
        tracker.log_params(run_id, params(59, "cfg"))  # what a real approach run logs
        for fold in FOLDS:
            fold_tags = {"level": "fold", "fold": fold, "point": str(point)}
            with tracker.run(f"{name}/{fold}", fold_tags, parent=run_id) as fold_run:
                tracker.log_params(fold_run, params(5, "fold"))
                history = [(100 * i, 1.0 / (i + 1)) for i in range(VALIDATIONS)]
                tracker.log_history(fold_run, TRAIN_LOSS, history)
                tracker.log_history(fold_run, VAL_LOSS, history)
                values = {m: 0.5 for m in METRIC_NAMES}
                tracker.log_metrics(fold_run, values | {"val_loss": 0.3, "train_seconds": 1.0})
                points = {"point": ["max F1", "at 0.5", "everything trip"]}
                tracker.log_table(
                    fold_run,
                    points | {m: [0.5, 0.4, 0.1] for m in METRIC_NAMES},
                    "operating_points",
                )
                tracker.client.set_tag(fold_run, "threshold", "0.5")
        tracker.log_metrics(run_id, {m: 0.5 for m in METRIC_NAMES} | {"val_loss": 0.3})


def client(uri, experiment, mine, barrier, results) -> None:
    """One client process: its share of the grid, after every client is ready. Whatever
    happens, it reaches the barrier and reports, so the benchmark never waits on it."""
    import logging

    logging.getLogger("mlflow").setLevel(logging.CRITICAL)  # each failure once, in the table
    failures, tracker = [], None
    try:
        from trip_exp.tracking.runs import Tracker

        tracker = Tracker(uri, experiment)
        logging.getLogger("mlflow.store.db.utils").setLevel(logging.CRITICAL)
    except Exception as err:
        failures += [
            f"{name}#{point}: client did not start: {one_line(err)}" for name, point in mine
        ]
    barrier.wait(timeout=900)
    for name, point in mine if tracker else ():
        try:
            one_job(tracker, name, point)
        except Exception as err:
            failures.append(f"{name}#{point}: {type(err).__name__}: {one_line(err)}")
    results.put(failures)


def one_line(err: BaseException) -> str:
    if "database is locked" in str(err):
        return "sqlite3.OperationalError: database is locked"
    lines = str(err).strip().splitlines()
    return lines[-1][:150] if lines else type(err).__name__


def load(uri: str, experiment: str, clients: int) -> tuple[float, list[str]]:
    from trip_exp.tracking.store import ensure_experiment

    ensure_experiment(uri, experiment)  # as a sweep does, before fanning out
    ctx = mp.get_context("spawn")
    barrier, results = ctx.Barrier(clients + 1), ctx.Queue()
    grid = jobs()
    procs = [
        ctx.Process(target=client, args=(uri, experiment, grid[i::clients], barrier, results))
        for i in range(clients)
    ]
    for p in procs:
        p.start()
    barrier.wait(timeout=900)
    started = time.perf_counter()
    failures = []
    for _ in procs:
        try:
            failures += results.get(timeout=1800)
        except queue.Empty:  # a client process died (killed, out of memory)
            failures.append("?#?: a client process died without reporting")
            break
    seconds = time.perf_counter() - started
    for p in procs:
        p.join(timeout=30)
        if p.is_alive():
            p.kill()
    return seconds, failures


def check(uri: str, experiment: str) -> dict[str, int]:
    """What the store holds afterwards, against the grid: lost, duplicated, unfinished."""
    from trip_exp.tracking.store import client_for

    c = client_for(uri)
    exp = c.get_experiment_by_name(experiment)
    runs, token = [], None
    while True:
        page = c.search_runs([exp.experiment_id], max_results=1000, page_token=token)
        runs += list(page)
        token = page.token
        if not token:
            break
    expected = {(name, str(point), None) for name, point in jobs()}
    expected |= {(f"{name}/{f}", str(point), "fold") for name, point in jobs() for f in FOLDS}
    seen: dict[tuple, int] = {}
    for r in runs:
        level = "fold" if "/" in r.info.run_name else None
        key = (r.info.run_name, r.data.tags.get("point"), level)
        seen[key] = seen.get(key, 0) + 1
    return {
        "runs": len(runs),
        "lost": len(expected - set(seen)),
        "duplicated": sum(n - 1 for n in seen.values() if n > 1),
        "unfinished": sum(r.info.status != "FINISHED" for r in runs),
    }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(folder: Path) -> tuple[str, dict]:
    env = os.environ | {"TRIP_EXP_SERVER_DIR": str(folder), "MLFLOW_PORT": str(free_port())}
    env |= {"PG_PORT": str(free_port())}
    script = PROJECT_ROOT / "scripts" / "mlflow_server.sh"
    done = subprocess.run([script, "start"], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the server did not start: {done.stderr}")
    os.environ["MLFLOW_TRACKING_USERNAME"] = "admin"
    os.environ["MLFLOW_TRACKING_PASSWORD"] = (folder / "admin_password").read_text().strip()
    return f"http://127.0.0.1:{env['MLFLOW_PORT']}", env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,4,16")
    parser.add_argument("--stores", default="sqlite,postgres")
    args = parser.parse_args()
    counts = [int(n) for n in args.clients.split(",")]
    stores = args.stores.split(",")
    runs = len(jobs()) * (1 + len(FOLDS))
    print(f"{len(jobs())} grid points, {runs} runs per load; {os.cpu_count()} CPUs")
    print(
        f"{'store':<9} {'clients':>7} {'seconds':>8} {'runs/s':>7} {'failed jobs':>11} "
        f"{'lost':>5} {'dup':>4} {'unfinished':>10}"
    )
    folder = Path(tempfile.mkdtemp(prefix="trip_exp-load-"))
    folder.chmod(0o755)  # PostgreSQL's own user reaches its data folder inside
    server_env = None
    try:
        for store in stores:
            if store == "postgres":
                uri, server_env = start_server(folder / "server")
            else:
                uri = f"sqlite:///{folder}/sqlite/mlflow.db"
                (folder / "sqlite").mkdir(exist_ok=True)
            for n in counts:
                experiment = f"load-{n}-clients"
                seconds, failures = load(uri, experiment, n)
                found = check(uri, experiment)
                print(
                    f"{store:<9} {n:>7} {seconds:>8.1f} {found['runs'] / seconds:>7.1f} "
                    f"{len(failures):>11} {found['lost']:>5} {found['duplicated']:>4} "
                    f"{found['unfinished']:>10}",
                    flush=True,
                )
                for f in sorted(set(f.split(": ", 1)[1] for f in failures))[:3]:
                    print(f"    e.g. {f}")
    finally:
        if server_env is not None:
            script = PROJECT_ROOT / "scripts" / "mlflow_server.sh"
            subprocess.run([script, "stop"], env=server_env, capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
