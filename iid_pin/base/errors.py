"""Errors that are the user's to fix: printed as one message, never as a traceback."""

import sys

class UserError(Exception):
    """Bad input (problem file, model, data file): the CLI prints it and exits with code 2.

    ``file`` and ``key`` name where the problem is, so the message can point at it.
    """

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        self.file = None if file is None else str(file)
        self.key = key
        self.detail = message
        where = ""
        if self.file and key:
            where = f"{self.file}: [{key}] "
        elif self.file:
            where = f"{self.file}: "
        elif key:
            where = f"[{key}] "
        super().__init__(where + message)


def script_exit_code(name: str, work) -> int:
    """Run a script's ``work()``: exit code 0 when it ends, 2 with one line ``NAME: error: …`` on stderr when the
    input was bad (a UserError)."""
    try:
        work()
    except UserError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    return 0
