"""``shared-attention bench NAME [options]``: every benchmark, by name (``BENCHES``).

Each row's summary is that bench's own parser description (tests/test_cli_help.py holds them
equal), so that ``bench --help`` lists every bench without importing any of them.
"""

from __future__ import annotations

import importlib
import sys

#: name -> (the module whose ``main(argv) -> int`` runs that benchmark, its one-line summary)
BENCHES: dict[str, tuple[str, str]] = {
    "runtime": (
        "shared_attention.bench.runtime",
        "The runtime's own overhead between processes on loopback, against raw Zenoh.",
    ),
    "geo": (
        "shared_attention.bench.geo",
        "The cost of perspective taking: GEO's assessment per resolution and object count.",
    ),
    "viman": (
        "shared_attention.bench.viman",
        "ViMan's accuracy (poses against the truth) and throughput (stereo pairs a second).",
    ),
    "mocap": (
        "shared_attention.bench.mocap",
        "Marker frames a second through identification, fit and filter, and the head orientation error.",
    ),
    "head_ctrl": (
        "shared_attention.bench.head_ctrl",
        "head_ctrl's settling time of 30 deg gaze shifts, and its control loop's real timing.",
    ),
    "face_tracker": (
        "shared_attention.bench.face_tracker",
        "face_tracker on rendered faces: orientation and position error by yaw, ms per frame.",
    ),
    "sim_camera": (
        "shared_attention.bench.sim_camera",
        "The simulator's camera rendering: milliseconds per stereo pair.",
    ),
    "ros2": (
        "shared_attention.bench.ros2",
        "What the ros2 component costs per message and at the ports' nominal rates.",
    ),
    "clock": ("shared_attention.bench.clock", "What the clock correction of several machines costs on one."),
    "follow_path": (
        "shared_attention.bench.follow_path",
        "The follow path with and without attention_behaviour, on the real system.",
    ),
    "placement": (
        "shared_attention.bench.placement",
        "GEO's 30 Hz assessment while visible_to's placement search runs.",
    ),
    "cpu_share": (
        "shared_attention.bench.cpu_share",
        "Where the processor goes in a running session, per component and thread.",
    ),
    "bill": (
        "shared_attention.bench.bill",
        "The product's processor and memory bill per component (all but sim), beside its goal.",
    ),
    "geo_replay": (
        "shared_attention.bench.geo_replay",
        "GEO's engine replayed offline on a launch's scoring record: its cost per person-cycle and its decisions.",
    ),
    "sim_timeline": (
        "shared_attention.bench.sim_timeline",
        "The simulator's world state over a day's timeline: the cost of a state call.",
    ),
    "rerun_memory": (
        "shared_attention.bench.rerun_memory",
        "Resident memory of a process logging to a rerun file, with and without the footer.",
    ),
    "two_hosts": (
        "shared_attention.bench.two_hosts",
        "The system across two network namespaces against one host: latency, clock error, recovery.",
    ),
}

USAGE = "usage: shared-attention bench NAME [options]   (shared-attention bench NAME --help: its options)"
#: the command's own one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Run one benchmark by name."


def help_text() -> str:
    """``bench --help``: every bench with its one-line summary."""
    width = max(map(len, BENCHES)) + 2
    rows = [f"  {name:<{width}}{summary}" for name, (_, summary) in BENCHES.items()]
    return "\n".join([USAGE, "", SUMMARY, "", "benches:", *rows])


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(help_text())
        return 0
    if not argv or argv[0] not in BENCHES:
        got = f"unknown bench {argv[0]!r}" if argv else "a bench NAME is needed"
        print(f"error: {got} (shared-attention bench --help lists them)", file=sys.stderr)
        return 2
    return int(importlib.import_module(BENCHES[argv[0]][0]).main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
