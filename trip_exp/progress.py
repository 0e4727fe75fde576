"""Progress for long work, also when output goes to a log file: there a bar redraws at most
every 15 s (one line each time, postfix updates included), so logs show how far a job is
without filling up; and a sweep's own line (jobs done, ETA) every 30 s."""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

from tqdm.auto import tqdm

from .locking import named_lock


class _Bar(tqdm):
    def set_postfix(self, ordered_dict=None, refresh=True, **kwargs):
        # In a log, a postfix change waits for the next periodic redraw instead of printing
        # a line of its own (with a stale count).
        super().set_postfix(ordered_dict, refresh=refresh and self._tty, **kwargs)


class _Lines:
    """A stream that drops tqdm's bare carriage returns (a log file would keep them)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        if text.strip("\r"):
            self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


class _LogBar(_Bar):
    """Without a terminal: each redraw is a plain line, and a bar that closes prints its
    final state once (a short bar would otherwise only ever show 0 %)."""

    @staticmethod
    def status_printer(file):
        def print_status(text):
            if text.strip():
                file.write(text.strip() + "\n")
                file.flush()

        return print_status

    def display(self, msg=None, pos=None):
        # No "0 %" line of its own when a bar opens: a log shows where it got, not where it began.
        if msg is None and self.n == 0:
            return True
        return super().display(msg, pos)

    def close(self):
        if not self.disable and self.n != self.last_print_n:
            self.refresh()
        super().close()


def bar(iterable=None, *, show: bool = True, **kwargs):
    """tqdm on stderr; off when `show` is False."""
    tty = sys.stderr.isatty()
    kwargs.setdefault("mininterval", 0.1 if tty else 15.0)
    kwargs.setdefault("leave", tty)
    kind, stream = (_Bar, sys.stderr) if tty else (_LogBar, _Lines(sys.stderr))
    b = kind(iterable, file=stream, disable=not show, ascii=not tty, **kwargs)
    b._tty = tty
    return b


def eta(elapsed: float, done: int, total: int) -> str:
    """'~3 min' left at the rate so far, or '?' before anything is done."""
    if done <= 0 or total <= done:
        return "?" if total > done else "0 s"
    left = elapsed / done * (total - done)
    return f"~{left:.0f} s" if left < 90 else f"~{left / 60:.0f} min"


STALL_HINT = (
    "sweep: every job has reported, some were stopped (KILLED), and the launcher is still "
    "waiting: a requeued Slurm job reruns by itself; one that was cancelled is waited on for "
    "ever where Slurm has no accounting (sacct). Ctrl-C is safe: the same command continues the "
    "stopped runs, keeping their finished folds."
)


def console_lock(sweep_dir: Path):
    """Held while a sweep's job prints its result block and while the sweep prints its own
    line, so that line never lands inside a block (the jobs are other processes)."""
    import hashlib

    digest = hashlib.sha256(str(Path(sweep_dir).resolve()).encode()).hexdigest()[:16]
    return named_lock(f"console-{digest}")


def print_block(text: str, sweep_dir: Path | None = None, file=None) -> None:
    """`text` in one write; in a sweep, under its `console_lock`."""
    stream = file or sys.stdout
    if sweep_dir is None:
        print(text, file=stream, flush=True)
        return
    with console_lock(sweep_dir):
        print(text, file=stream, flush=True)


class SweepProgress(threading.Thread):
    """Prints `sweep: k/N jobs done (...), ETA ...` every `every` seconds from the status
    files the jobs write into the sweep folder, until stopped."""

    def __init__(self, sweep_dir: Path, total: int, status_file: str, every: float = 30.0):
        super().__init__(daemon=True, name="sweep-progress")
        self.sweep_dir, self.total, self.status_file = sweep_dir, total, status_file
        self.every, self.start_time, self.done = every, time.monotonic(), threading.Event()

    def run(self) -> None:
        hinted, stalled = False, 0
        while not self.done.wait(self.every):
            print_block(self.line(), self.sweep_dir, sys.stderr)
            # Every job reported, some stopped, and the launcher still waits: on a Slurm
            # without accounting (`sacct`) submitit never learns that a cancelled job ended.
            stalled = stalled + 1 if self.ended_with_stops() else 0
            if stalled >= 3 and not hinted:
                print(STALL_HINT, file=sys.stderr, flush=True)
                hinted = True

    def statuses(self) -> list[str]:
        found = []
        for path in self.sweep_dir.glob(f"*/{self.status_file}"):
            try:
                found.append(json.loads(path.read_text()).get("status", "?"))
            except (OSError, ValueError):  # being written
                continue
        return found

    def ended_with_stops(self) -> bool:
        found = self.statuses()
        return bool(self.total) and len(found) >= self.total and "KILLED" in found

    def line(self) -> str:
        statuses = self.statuses()
        counts = {s: statuses.count(s) for s in sorted(set(statuses))}
        what = ", ".join(f"{n} {s}" for s, n in counts.items()) or "none yet"
        elapsed = time.monotonic() - self.start_time
        total = self.total or "?"
        left = eta(elapsed, len(statuses), self.total) if self.total else "?"
        done = f"{len(statuses)}/{total} jobs done ({what})"
        return f"sweep: {done}, {elapsed / 60:.0f} min in, ETA {left}"

    def stop(self) -> None:
        self.done.set()
