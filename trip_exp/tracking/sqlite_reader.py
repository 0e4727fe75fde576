"""Read-only queries straight on a local sqlite MLflow store, without importing MLflow: what a
repeated sweep and a dry run ask first (is this approach finished? which runs are RUNNING?).
Every reader raises LookupError when it cannot answer, so the caller asks MLflow instead."""

from __future__ import annotations

from pathlib import Path

_FINISHED_SQL = """
SELECT r.run_uuid, r.name FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'resume_key' AND h.value = ?
WHERE e.name = ? AND e.lifecycle_stage = 'active' AND r.lifecycle_stage = 'active'
  AND r.status = 'FINISHED'
  AND NOT EXISTS (SELECT 1 FROM tags p WHERE p.run_uuid = r.run_uuid
                  AND p.key = 'mlflow.parentRunId')
ORDER BY r.start_time DESC LIMIT 1
"""


def sqlite_path(uri: str) -> Path | None:
    """The file a `sqlite:///` URI names (whether or not it exists); None for any other URI."""
    return Path(uri.removeprefix("sqlite:///")) if uri.startswith("sqlite:///") else None


def read_store(uri: str, sql: str, args: tuple) -> list[tuple]:
    """Rows of a read-only query on a local sqlite store; LookupError when there is none or
    it cannot be read (not sqlite, no file yet, another schema)."""
    import sqlite3

    path = sqlite_path(uri)
    if path is None or not path.is_file():
        raise LookupError(uri)
    try:
        con = sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True, timeout=30)
        try:
            return con.execute(sql, args).fetchall()
        finally:
            con.close()
    except sqlite3.Error as err:
        raise LookupError(str(err)) from None


def experiment_exists(uri: str, name: str) -> bool:
    """Whether a local sqlite store already holds the experiment (without importing MLflow)."""
    sql = "SELECT 1 FROM experiments WHERE name = ? AND lifecycle_stage = 'active'"
    try:
        return bool(read_store(uri, sql, (name,)))
    except LookupError:
        return False


def finished_approach(uri: str, experiment: str, key: str) -> tuple[str, str] | None:
    """The same look-up as `Tracker.finished_run`, read-only, straight from MLflow's sqlite
    tables. Raises LookupError whenever it cannot answer, so the caller asks MLflow."""
    if not experiment_exists(uri, experiment):
        raise LookupError(experiment)  # MLflow creates it
    rows = read_store(uri, _FINISHED_SQL, (key, experiment))
    return rows[0] if rows else None


_UNFINISHED_SQL = """
SELECT r.run_uuid, r.status FROM runs r
JOIN experiments e ON e.experiment_id = r.experiment_id
JOIN tags h ON h.run_uuid = r.run_uuid AND h.key = 'resume_key' AND h.value = ?
WHERE e.name = ? AND e.lifecycle_stage = 'active' AND r.lifecycle_stage = 'active'
  AND r.status IN ('KILLED', 'FAILED')
  AND NOT EXISTS (SELECT 1 FROM tags p WHERE p.run_uuid = r.run_uuid
                  AND p.key = 'mlflow.parentRunId')
ORDER BY r.start_time DESC LIMIT 1
"""
_KEPT_SQL = """
SELECT f.value FROM runs r
JOIN tags p ON p.run_uuid = r.run_uuid AND p.key = 'mlflow.parentRunId' AND p.value = ?
JOIN tags f ON f.run_uuid = r.run_uuid AND f.key = 'fold'
WHERE r.status = 'FINISHED' AND r.lifecycle_stage = 'active' ORDER BY f.value
"""


def continued_approach(uri: str, experiment: str, key: str) -> tuple[str, str, list[str]] | None:
    """The stopped (KILLED or FAILED) approach run a job with this resume key continues, as
    `Tracker.unfinished_run` finds it: (run id, status, the folds it keeps), or None."""
    if not experiment_exists(uri, experiment):
        return None
    rows = read_store(uri, _UNFINISHED_SQL, (key, experiment))
    if not rows:
        return None
    run_id, status = rows[0]
    return run_id, status, [f for (f,) in read_store(uri, _KEPT_SQL, (run_id,))]
