"""The command-line parser of ``animat`` and of the ``python -m animat.bench_*`` scripts:
argparse's, with its mistakes one line on stderr (what is wrong, and where the help is) and
exit status 2, like every other user's mistake; ``--help`` is unchanged.

:func:`user_errors` does the same for the mistakes a command finds once it runs (an unknown
preset, a config value out of range, a file that is not there)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what the user asked for; printed as one line."""


#: What a user's mistake raises: one line and :data:`EXIT_USAGE`, never a traceback.
USER_ERRORS = (UserError, ValueError, TypeError, FileNotFoundError, PermissionError)


class OneLineParser(argparse.ArgumentParser):
    """``animat run: error: unrecognized arguments: --bogus 1 (see animat run --help)``; the
    subcommands' parsers are of the same class (``add_subparsers`` makes them so)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def check_output(self, path: str | None, flag: str = "--json") -> None:
        """Refuse, as an argument mistake, an output file (``flag``'s) that cannot be
        written (:func:`check_output_file`)."""
        try:
            check_output_file(path, flag)
        except ValueError as exc:
            self.error(str(exc))


def check_output_file(path: str | None, flag: str = "--json") -> None:
    """``ValueError`` when the output file ``path`` (``flag``'s; None: none asked for)
    cannot be written: checked before the work, so that minutes of it are not lost at the
    end."""
    if path:
        from animat.files import check_writable

        check_writable(path, f"give {flag} a file in a folder that takes files")


def error_line(prog: str, exc: BaseException) -> str:
    """``PROG: error: MSG``, MSG the first line of the exception's text (its type's name
    when it has none)."""
    text = str(exc).strip()
    return f"{prog}: error: {text.splitlines()[0] if text else type(exc).__name__}"


def user_errors(prog: str, run: Callable[[], int | None]) -> int:
    """Run a command; a user's mistake it raises (:data:`USER_ERRORS`) becomes one line on
    stderr and :data:`EXIT_USAGE` (``ANIMAT_DEBUG=1`` lets the traceback through)."""
    try:
        return int(run() or 0)
    except USER_ERRORS as exc:
        if os.environ.get("ANIMAT_DEBUG"):
            raise
        print(error_line(prog, exc), file=sys.stderr)
        return EXIT_USAGE
