"""An ``argparse`` parser whose refusals are one line: the project's command-line contract."""

from __future__ import annotations

import argparse
from typing import NoReturn


class OneLineParser(argparse.ArgumentParser):
    """
    ``argparse.ArgumentParser`` that refuses bad arguments with one line and exit status 2.

    argparse prints its usage block before the error; every command of the project (the
    core's ``rotor-monitor``, the demo, the nodes' own arguments) answers bad input with
    ``prog: error: message`` alone, which scripts and logs can read.
    """

    def error(self, message: str) -> NoReturn:  # noqa: D102 - argparse's own method
        self.exit(2, f'{self.prog}: error: {message}\n')
