"""A component's declared parameters (``Component.params``) as command-line options.

``--dwell-s`` for ``dwell_s``; each option's text is parsed by its declared type and checked
against its rule at parse time (named bounds wait for the component's ``resolve_bounds`` at start:
``ComponentShell.serve`` checks them there). A ``Vec`` takes its elements as separate words, a
``Bool`` is ``--x`` / ``--no-x``, a ``ListOf`` is the option repeated.
"""

from __future__ import annotations

import argparse
from typing import Any

from shared_attention.interfaces.declaration import Arg, ArgError, Bool, ListOf, OneOf, UnresolvedBound, Vec


def flag(arg: Arg) -> str:
    return "--" + arg.name.replace("_", "-")


def add_params(parser: argparse.ArgumentParser, params: tuple[Arg, ...]) -> None:
    for p in params:
        default = None if not p.optional else p.default
        help_text = f"{p.type}" + (f": {p.doc}" if p.doc else "") + ("" if default is None else f" (default {default})")
        kw: dict[str, Any] = {
            "dest": p.name,
            "default": default,
            "help": help_text.replace("%", "%%"),
            "required": not p.optional,
        }
        if isinstance(p.type, Bool):
            parser.add_argument(flag(p), action=argparse.BooleanOptionalAction, **kw)
        elif isinstance(p.type, Vec):
            parser.add_argument(flag(p), type=float, nargs=len(p.type.names), metavar=p.type.names, **kw)
        elif isinstance(p.type, ListOf):  # repeated: --rigid-body A=1 --rigid-body B=2
            kw["default"] = None  # argparse appends to its default: the declared one is filled at start
            parser.add_argument(
                flag(p), action="append", type=_parser(Arg(p.name, p.type.item)), metavar=p.name.upper(), **kw
            )
        elif isinstance(p.type, OneOf):
            parser.add_argument(flag(p), choices=p.type.choices, **kw)
        else:
            parser.add_argument(flag(p), type=_parser(p), metavar=p.name.upper(), **kw)


def _parser(p: Arg):
    def parse(text: str) -> Any:
        try:
            value = p.type.parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {p.type}") from None
        try:
            return p.type.check(value, flag(p), {})
        except UnresolvedBound:
            return value  # checked at start, once the component has resolved its bounds
        except ArgError as e:
            raise argparse.ArgumentTypeError(f"{text} {e.reason} (wants {e.wants})") from None

    parse.__name__ = str(p.type)  # argparse names the type in its messages
    return parse
