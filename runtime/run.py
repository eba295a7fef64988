"""Run one component as its own process: ``shared-attention component NAME [options]``.

``python -m shared_attention.runtime.run NAME [options]`` is the same; the launcher starts the
simulator that way, and its fork server (``spare --fork-server SPEC...``: runtime/fork_server.py)
runs the same ``main`` in each component it forks.

Exit codes: 0 stopped, 1 failed while running, 2 a configuration error (the scenario, an option,
the Zenoh configuration: one line in the log, and the launcher does not restart it).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from shared_attention.runtime.cli_args import CommandParser
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.component import ContractError
from shared_attention.runtime.config_error import EXIT_CONFIG, ConfigError
from shared_attention.runtime.fork_server import FORK_SERVER, serve_forks
from shared_attention.runtime.heap import hold_freed_heap
from shared_attention.runtime.lean_imports import REFUSED, REFUSED_BY_COMPONENT, refuse_imports
from shared_attention.runtime.params import add_params
from shared_attention.runtime.recording import SegmentedRecording, add_recording_arguments
from shared_attention.runtime.registry import COMPONENTS, shell_class
from shared_attention.runtime.stop_signals import stop_on_signals
from shared_attention.runtime.zenoh_session import RouterUnreachable, ZenohConfigError, open_component
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.yamlread import ScenarioError

CONFIG_ERROR_EXIT = EXIT_CONFIG  # runtime/launcher.py does not restart a component that exits with it


#: the one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Run one component in the foreground."


def common_parser(component: str | None) -> argparse.ArgumentParser:
    """The options every component takes; ``component`` None: the help of ``component`` itself."""
    name = component or "NAME"
    p = CommandParser(
        prog=f"shared-attention component {component}" if component else "shared-attention component",
        description=SUMMARY,
        epilog=None
        if component
        else f"NAME: one of {', '.join(COMPONENTS)} (or package.module:Class); "
        f"shared-attention component NAME --help adds that component's own options",
    )
    if component is None:
        p.add_argument("name", metavar=name, help="the component to run")
    p.add_argument("--scenario", default="face_to_face", help="built-in scenario name or YAML file")
    p.add_argument("--run-dir", type=Path, default=None, help="session directory (logs, rrd)")
    p.add_argument("--seed", type=int, default=0, help="the simulator's random seed (noise, jitter)")
    p.add_argument(
        "--router", default=None, help="Zenoh router endpoint (default: $SA_ROUTER, else tcp/127.0.0.1:7447)"
    )
    p.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 configuration file")
    p.add_argument("--log-level", default="INFO", help="logging level: DEBUG, INFO (default), WARNING, ERROR")
    p.add_argument(
        "--record-ports",
        action="store_true",
        help="also log every published message to the rerun stream (runtime/port_record.py)",
    )
    p.add_argument(
        "--connect",
        type=port_source,
        action="append",
        default=[],
        metavar="PORT=COMPONENT/PORT",
        help="wire an in port to another source than its default (a launch's rewiring, kept across restarts)",
    )
    add_recording_arguments(p)
    return p


def port_source(text: str) -> tuple[str, str]:
    """``--connect joint_state=head_ctrl/joint_state`` -> ``("joint_state", "head_ctrl/joint_state")``."""
    port, sep, source = text.partition("=")
    comp, slash, out = source.partition("/")
    if not sep or not port or not slash or not comp or not out:
        raise argparse.ArgumentTypeError(f"{text!r}: want PORT=COMPONENT/PORT")
    return port, source


#: ``run spare --fork-server SPEC...``: the launch's fork server, for any of its components
SPARE = "spare"


def load_components(specs: list[str]) -> None:
    """Import every component of ``specs``, check its code and do its costly loads (``preload``)."""
    for spec in specs:
        cls = shell_class(spec) if spec in COMPONENTS else shell_class(spec, {spec: spec})
        cls.check_code()
        cls.preload()


def start_timesync(session, clock: Clock):
    """On a deployment (``SA_CLOCK_SYNC=on``): the clock's offset to the router host, estimated
    before the component starts and then kept (runtime/timesync_zenoh.py); else None."""
    from shared_attention.runtime.timesync_zenoh import TimeSync, bound_ms, sync_mode

    if sync_mode() != "on":
        return None
    ts = TimeSync(session, clock, bound_ms())
    ts.burst(8)  # no reply (the router host not there yet): flagged until the next refresh
    return ts.start()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # pandas: ~28 MB a process that rerun's arrays never need; and what one component never needs
    refuse_imports(REFUSED + REFUSED_BY_COMPONENT.get(argv[0] if argv else "", ()))  # (runtime/lean_imports.py)
    if argv[:2] == [SPARE, FORK_SERVER]:
        specs = argv[2:]
        return serve_forks(lambda: load_components(specs), main)
    if argv and argv[0] in ("-h", "--help"):
        common_parser(None).print_help()
        return 0
    if not argv or (argv[0] not in COMPONENTS and ":" not in argv[0]):
        got = f"unknown component {argv[0]!r}" if argv else "a component NAME is needed"
        print(f"error: {got}: one of {', '.join(COMPONENTS)} (or package.module:Class)", file=sys.stderr)
        return 2
    spec = argv.pop(0)
    cls = shell_class(spec) if spec in COMPONENTS else shell_class(spec, {spec: spec})
    name = cls.declaration.name
    parser = common_parser(name)
    add_params(parser, cls.declaration.params)
    cls.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cls.check_code()  # before any connection: a contract the code does not cover fails at once
    except ContractError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    logging.basicConfig(
        level=args.log_level.upper(), stream=sys.stderr, format=f"%(asctime)s {name} %(levelname)s %(message)s"
    )
    log = logging.getLogger(name)
    hold_freed_heap()  # no page faults per message (runtime/heap.py); the trimmer gives bursts back
    try:
        knowledge = load_knowledge(args.scenario)
        clock = Clock.from_env()
        session = open_component(args.router, args.zenoh_config)
        timesync = start_timesync(session, clock)
    except (ScenarioError, ZenohConfigError, ValueError) as e:
        log.error("configuration error: %s", e)
        logging.shutdown()
        return CONFIG_ERROR_EXIT
    except RouterUnreachable as e:
        log.error("%s", e)
        logging.shutdown()
        return 1
    recording = SegmentedRecording.from_env(name, args.run_dir, args.rr_level)
    shell = cls(args, session, knowledge, clock, recording.stream)
    shell.timesync = timesync
    shell.scalars = recording.scalars
    recording.on_swap = lambda stream: setattr(shell, "rr", stream)
    stop_on_signals(shell.stopping)
    code = 0
    try:
        shell.serve()
    except ContractError as e:  # the code does not cover the contract: one line, no traceback
        logging.getLogger(name).error("%s", e)
        code = 1
    except ConfigError as e:  # one clear line, and no restart (runtime/config_error.py)
        print(f"{name}: configuration error: {e}", file=sys.stderr, flush=True)
        code = EXIT_CONFIG
    except ScenarioError as e:  # found by the component's own setup (e.g. the simulator's world)
        log.error("configuration error: %s", e)
        code = CONFIG_ERROR_EXIT
    except Exception:
        log.exception("component failed")
        code = 1
    finally:
        if timesync is not None:
            timesync.stop()
        recording.close(5.0)
        session.close()
    logging.shutdown()
    os._exit(code)  # Zenoh's background threads must not hold the process


if __name__ == "__main__":
    sys.exit(main())
