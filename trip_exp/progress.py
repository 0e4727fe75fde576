"""Progress bars for long work, also when output goes to a log file: there a bar redraws at
most every 30 s (one line each time, postfix updates included), so logs show how far a job
is without filling up."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


class _Bar(tqdm):
    def set_postfix(self, ordered_dict=None, refresh=True, **kwargs):
        # In a log, a postfix change waits for the next periodic redraw instead of printing
        # a line of its own (with a stale count).
        super().set_postfix(ordered_dict, refresh=refresh and self._tty, **kwargs)


def bar(iterable=None, *, show: bool = True, **kwargs):
    """tqdm on stderr; off when `show` is False."""
    tty = sys.stderr.isatty()
    kwargs.setdefault("mininterval", 0.1 if tty else 30.0)
    kwargs.setdefault("leave", tty)
    b = _Bar(iterable, file=sys.stderr, disable=not show, ascii=not tty, **kwargs)
    b._tty = tty
    return b
