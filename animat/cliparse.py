"""The command-line parser of ``animat`` and of the ``python -m animat.bench_*`` scripts:
argparse's, with its mistakes one line on stderr (what is wrong, and where the help is) and
exit status 2, like every other user's mistake; ``--help`` is unchanged."""

from __future__ import annotations

import argparse

EXIT_USAGE = 2


class OneLineParser(argparse.ArgumentParser):
    """``animat run: error: unrecognized arguments: --bogus 1 (see animat run --help)``; the
    subcommands' parsers are of the same class (``add_subparsers`` makes them so)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
