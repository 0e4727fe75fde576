"""Progress bars for long work, also when output goes to a log file: there a bar redraws at
most every 30 s (one line each time), so logs show how far a job is without filling up."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


def bar(iterable=None, *, show: bool = True, **kwargs):
    """tqdm on stderr; off when `show` is False."""
    tty = sys.stderr.isatty()
    kwargs.setdefault("mininterval", 0.1 if tty else 30.0)
    kwargs.setdefault("leave", tty)
    return tqdm(iterable, file=sys.stderr, disable=not show, ascii=not tty, **kwargs)
