"""The ``shared-attention`` command line: one table of commands, each module imported only when run.

``COMMANDS`` maps a command to the module whose ``main(argv) -> int`` runs it and to its one-line
summary, which is that command's own parser description (tests/test_cli_help.py holds them equal),
so that ``shared-attention --help`` lists every command without importing any of them.
"""

from __future__ import annotations

import importlib
import sys
from importlib.metadata import PackageNotFoundError, version

#: command -> (the module whose ``main(argv) -> int`` runs it, its one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "launch": (
        "shared_attention.evaluation.session",
        "Run the whole system on one scenario, watch it and score it against the ground truth.",
    ),
    "ps": ("shared_attention.runtime.cli", "List the live components: status, messages in and out, services."),
    "call": ("shared_attention.runtime.cli", "Call a service of a live component; an activity is waited for."),
    "component": ("shared_attention.runtime.cli", "Run one component in the foreground."),
    "eval": ("shared_attention.evaluation.run", "Score scenarios through the real multi-process system."),
    "faults": (
        "shared_attention.evaluation.faults",
        "Inject faults into one face_to_face session and measure each one's outage and recovery.",
    ),
    "play": (
        "shared_attention.runtime.playback",
        "Recompute a recorded session: its raw inputs through the components again.",
    ),
    "export": ("shared_attention.modules.ros2.export", "Write a recorded session as ROS 2 messages to an MCAP file."),
    "merge": (
        "shared_attention.runtime.recording",
        "Merge a run directory's recording parts into its session recording.",
    ),
    "soak": ("shared_attention.evaluation.soak", "Run one long session and watch it for drift."),
    "tags": ("shared_attention.modules.viman.cli", "AprilTag tools: detect tags in image files, offline."),
    "faces": ("shared_attention.modules.face_tracker.cli", "Face tools: head poses in photos or videos."),
    "mocap": ("shared_attention.modules.mocap_client.cli", "Motion-capture tools: head poses from a C3D recording."),
    "bench": ("shared_attention.bench.cli", "Run one benchmark by name."),
    "check": (
        "shared_attention.bench.guard",
        "The regression guard: fail when a benchmark ratio exceeds its goal by more than the slack.",
    ),
    "report": (
        "shared_attention.evaluation.report",
        "Run the benchmarks and evaluations and write the results page: tables beside their goals, plots.",
    ),
}
#: commands whose module also reads the command's own name (one module serves several commands)
WITH_NAME = {"ps", "call", "component"}

USAGE = "usage: shared-attention COMMAND [options]   (shared-attention COMMAND --help: its options)"


def package_version() -> str:
    """The installed distribution's version (``pyproject.toml``)."""
    try:
        return version("shared-attention")
    except PackageNotFoundError:
        return "unknown (not installed)"


def help_text() -> str:
    """The top-level help: every command with its one-line summary."""
    width = max(map(len, COMMANDS)) + 2
    lines = [
        USAGE,
        "",
        "A robot shares a person's visual attention through geometric reasoning in 3D "
        "(Marin-Urias et al., Humanoids 2009).",
        "",
        "commands:",
        *(f"  {name:<{width}}{summary}" for name, (_, summary) in COMMANDS.items()),
        "",
        "options:",
        f"  {'-h, --help':<{width + 2}}this list",
        f"  {'--version':<{width + 2}}the version",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print("error: a COMMAND is needed (shared-attention --help lists them)", file=sys.stderr)
        return 2
    cmd = argv[0]
    if cmd in ("-h", "--help"):
        print(help_text())
        return 0
    if cmd == "--version":
        print(f"shared-attention {package_version()}")
        return 0
    if cmd not in COMMANDS:
        print(f"error: unknown command {cmd!r} (shared-attention --help lists them)", file=sys.stderr)
        return 2
    run = importlib.import_module(COMMANDS[cmd][0]).main
    return int(run(argv if cmd in WITH_NAME else argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
