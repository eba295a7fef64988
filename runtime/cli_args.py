"""What every command's parser shares: one-line errors (exit 2) and ``--json FILE``.

``CommandParser`` is argparse's parser with a bad argument reported as one line on stderr
(``shared-attention eval: error: ...``) and exit status 2, the usage left to ``--help``.

``--json FILE`` means one thing for every command: write JSON to FILE, ``-`` for stdout.
With ``-`` stdout holds exactly one JSON document: whatever the command prints for a person
(tables, progress) goes to stderr while ``JsonOut`` is open. A command that saves its results
as it goes (``partial=True``) updates the file after each step; stdout gets only the final one.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

import numpy as np

STDOUT = "-"


class CommandParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")


def add_json_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--json FILE``: write ``what`` (e.g. "one row per fault") as JSON to FILE, ``-`` for stdout."""
    p.add_argument(
        "--json",
        metavar="FILE",
        default=None,
        help=f"write {what.replace('%', '%%')} to FILE as JSON ('-': stdout)",
    )


def dumps(obj: object) -> str:
    """Indented JSON; numpy scalars as plain numbers, paths and anything else JSON lacks as text."""
    return json.dumps(obj, indent=1, default=lambda v: v.item() if isinstance(v, np.generic) else str(v))


class JsonOut:
    """Where a command's ``--json`` goes (None: nowhere). A context: with ``-``, text goes to stderr."""

    def __init__(self, target: str | Path | None):
        self.target = None if target is None else str(target)
        self._stdout = sys.stdout
        self._redirect: contextlib.AbstractContextManager | None = None

    def __enter__(self) -> JsonOut:
        if self.target == STDOUT:
            self._stdout = sys.stdout
            self._redirect = contextlib.redirect_stdout(sys.stderr)
            self._redirect.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._redirect is not None:
            self._redirect.__exit__(*exc)
            self._redirect = None

    def write(self, obj: object, partial: bool = False) -> None:
        """Write ``obj``; ``partial``: a step of a longer run (a file gets it, stdout waits for the end)."""
        if self.target is None:
            return
        if self.target == STDOUT:
            if not partial:
                self._stdout.write(dumps(obj) + "\n")
                self._stdout.flush()
            return
        path = Path(self.target)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(dumps(obj) + "\n")
