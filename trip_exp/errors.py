"""The one base class of the problems a user can fix (a config value, a data file, a missing
checkpoint, an unreachable store): every command reports them as one line and exits with
`USER_EXIT`; any other exception is a bug, reported with its traceback."""

USER_EXIT = 2


class UserError(Exception):
    """Something the user can fix; the message names the key, file or value."""
