"""The one base class of the problems a user can fix (a config value, a data file, a missing
checkpoint, an unreachable store): every command reports them as one line and exits with
`USER_EXIT`; any other exception is a bug, reported with its traceback."""

import signal

USER_EXIT = 2


class UserError(Exception):
    """Something the user can fix; the message names the key, file or value."""


class Killed(BaseException):
    """SIGINT or SIGTERM arrived; a BaseException so that `except Exception` cannot swallow it."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
