"""Every ``SA_*`` environment variable of the system, in one table (``KNOBS``), read through ``value``.

A knob is user-facing (a person sets it), internal (the launcher sets it for the processes it
starts, so that every component of a launch agrees) or test (only the test suite reads it). Each
reading site parses and checks its knob's text and applies the default that the table states;
``value`` refuses a name that is not in the table, so that a new knob cannot go unlisted.
``markdown_table()`` renders the table for docs/KNOBS.md.

It lives in ``interfaces``, the bottom layer, because ``interfaces/keys.py`` reads ``SA_NAMESPACE``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

SCOPES = ("user", "internal", "test")


@dataclass(frozen=True)
class Knob:
    """One environment variable: its name, what it changes, its default (as text), who sets it."""

    name: str
    meaning: str
    default: str
    scope: str

    def __post_init__(self) -> None:
        if self.scope not in SCOPES:
            raise ValueError(f"knob {self.name}: scope must be one of {', '.join(SCOPES)}, got {self.scope!r}")


KNOBS: dict[str, Knob] = {
    k.name: k
    for k in (
        Knob(
            "SA_ROUTER",
            "the Zenoh router endpoint that a component, `ps` and `call` connect to",
            "components: tcp/127.0.0.1:7447; ps and call: every live launch of this user",
            "user",
        ),
        Knob(
            "SA_NAMESPACE",
            "the first chunk of every Zenoh key, so that several systems share one Zenoh network",
            "sa",
            "user",
        ),
        Knob(
            "SA_LOOP_NICENESS",
            "niceness added to the loop's processes (the components and the launcher's router threads); "
            "0 leaves the default priority",
            "-5",
            "user",
        ),
        Knob(
            "SA_CLOCK_EPOCH_NS",
            "the launch's clock epoch (ns since the Unix epoch): every process of a launch shares one time base",
            "this process's start",
            "internal",
        ),
        Knob(
            "SA_CLOCK_SCALE",
            "system time per wall second (`launch --time-scale`)",
            "1",
            "internal",
        ),
        Knob(
            "SA_CLOCK_SYNC",
            "on: correct this host's clock to the router host's (a deployment); off: trust the clocks",
            "unset: one machine, no correction",
            "internal",
        ),
        Knob(
            "SA_CLOCK_BOUND_MS",
            "the clock uncertainty (ms) above which a host's outputs are flagged unsynced",
            "2.0",
            "internal",
        ),
        Knob(
            "SA_CLOCK_TEST_OFFSET_MS",
            "shifts this host's clock by a constant (ms), to test the clock correction on one machine",
            "0",
            "internal",
        ),
        Knob(
            "SA_HOST",
            "the deployment host a component runs on (shown by `ps`)",
            "unset: one machine",
            "internal",
        ),
        Knob(
            "SA_STAMP_WINDOW_S",
            "how far from the clock an input's stamp may be (s); a replay of an older recording widens it",
            "86400",
            "internal",
        ),
        Knob(
            "SA_RECORDING_ID",
            "the rerun recording id that every process of a launch logs into",
            "unset: a recording of the process's own",
            "internal",
        ),
        Knob(
            "SA_SEGMENT_EPOCH_NS",
            "the launch's start (ns): recording segments count from it",
            "0",
            "internal",
        ),
        Knob(
            "SA_SEGMENT_S",
            "recording segment length (s), `launch --segment`",
            "600",
            "internal",
        ),
        Knob(
            "SA_RERUN_URL",
            "the gRPC address of a live rerun viewer every process also streams to (`launch --viewer`)",
            "unset: no live viewer",
            "internal",
        ),
        Knob(
            "SA_VALGRIND",
            "1: run the AprilTag detector's test under valgrind (10 to 50 s)",
            "unset: skipped",
            "test",
        ),
        Knob(
            "SA_NETNS",
            "1: run the two-host tests in network namespaces (root, a quiet machine)",
            "unset: skipped",
            "test",
        ),
        Knob(
            "SA_VIEWER_TEST",
            "a mark the viewer test puts in a launch's environment, to find that launch's rerun processes",
            "unset",
            "test",
        ),
        Knob(
            "SA_TEST_SUITE",
            "a mark the test suite puts in the environment of every process it starts, to find any left running",
            "unset",
            "test",
        ),
        Knob(
            "SA_TEST_SYSTEM_START_S",
            "seconds the loopback security test waits for the whole system to start",
            "40",
            "test",
        ),
    )
}


def value(name: str, env: Mapping[str, str] | None = None) -> str | None:
    """The knob's text from ``env`` (default ``os.environ``), stripped; None when unset or blank.

    Raises KeyError for a name that is not in ``KNOBS``."""
    if name not in KNOBS:
        raise KeyError(f"{name} is not a knob of interfaces/knobs.py (KNOBS lists them all)")
    text = (os.environ if env is None else env).get(name, "").strip()
    return text or None


def markdown_table(scopes: tuple[str, ...] = ("user",)) -> str:
    """The knobs of ``scopes`` as a Markdown table (name, meaning, default, scope)."""
    bad = [s for s in scopes if s not in SCOPES]
    if bad:
        raise ValueError(f"scopes must be among {', '.join(SCOPES)}, got {', '.join(bad)}")
    lines = ["| variable | meaning | default | set by |", "|---|---|---|---|"]
    setter = {"user": "you", "internal": "the launcher", "test": "the test suite"}
    for k in KNOBS.values():
        if k.scope in scopes:
            lines.append(f"| `{k.name}` | {k.meaning} | {k.default} | {setter[k.scope]} |")
    return "\n".join(lines)
