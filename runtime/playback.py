"""``shared-attention play RUN_DIR|SESSION.rrd [--speed X] [--json FILE]``: recompute a recorded session.

A session launched with ``--record`` holds the simulator's raw inputs (``inputs/markers``,
``inputs/stereo``, ``inputs/joint_state``: the exact encoded payloads, compressed losslessly, with
their ``stamp_ns`` and ``sent_ns``), in ``session.rrd`` or, for a long one, its segments.
Playback launches mocap_client, viman, geo, attention_behaviour and head_ctrl (not the simulator) on the session's
scenario, publishes the payloads again on the simulator's keys at their recorded timing
(``--speed`` times faster), collects GEO's attention events and prints them.

Determinism: the payloads are identical and every stage stamps its output with its input's
``stamp_ns``, so GEO's dwell runs on recorded stamps; but GEO assesses at 30 Hz on the latest head
pose, so which poses get assessed depends on the scheduling. Two plays give the same sequence of
events ``(kind, name)`` with stamps equal within two GEO periods (where the dwell starts and where
it completes may each move by one cycle): ``STAMP_TOLERANCE_S`` at GEO's nominal 30 Hz, or two of
the periods measured in the plays (``geo_period_s``, the median spacing of GEO's attention stamps)
when a loaded machine runs GEO slower; ``same_events`` checks that.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from shared_attention.interfaces import keys
from shared_attention.runtime.stop_signals import stop_on_signals

#: the one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Recompute a recorded session: its raw inputs through the components again."

INPUT_PORTS: tuple[str, ...] = ("markers", "stereo", "joint_state")
PLAY_COMPONENTS: tuple[str, ...] = ("mocap_client", "viman", "geo", "attention_behaviour", "head_ctrl")
STAMP_TOLERANCE_S = 2 / 30


@dataclass(frozen=True)
class RecordedInput:
    sent_ns: int
    stamp_ns: int
    port: str
    payload: bytes


def recording_paths(path: Path) -> list[Path]:
    """The recording files of a run directory (session.rrd or its segments), or ``path`` itself."""
    from shared_attention.runtime.recording import recording_files

    path = Path(path)
    if path.is_dir():
        files = recording_files(path)
        if not files:
            raise ValueError(
                f"{path}: no session recording (session.rrd or session-NNNN.rrd); "
                f"if its launcher died, run: shared-attention merge {path}"
            )
        return files
    return [path]


def read_inputs(rrd: Path) -> list[RecordedInput]:
    """Every recorded input of ``rrd`` (a file, or a run directory: all its segments), in the order
    the simulator sent them."""
    out: list[RecordedInput] = []
    for path in recording_paths(rrd):
        out.extend(_read_file(path))
    if not out:
        raise ValueError(f"{rrd}: no recorded inputs (inputs/markers, ...): was it launched with --record?")
    out.sort(key=lambda r: (r.sent_ns, INPUT_PORTS.index(r.port)))
    return out


def _read_file(path: Path) -> list[RecordedInput]:
    from shared_attention.runtime.recording import read_payloads

    return [
        RecordedInput(sent, stamp, entity.removeprefix("inputs/"), data)
        for entity, stamp, sent, data in read_payloads(path, [f"inputs/{port}" for port in INPUT_PORTS])
    ]


def session_scenario(rrd: Path) -> tuple[str, int]:
    """The scenario (path or name) and seed of the session that wrote ``rrd`` (its launch.json)."""
    rrd = Path(rrd)
    info = json.loads(((rrd if rrd.is_dir() else rrd.parent) / "launch.json").read_text())
    return info["scenario"], int(info.get("seed", 0))


def publish_inputs(put, inputs: list[RecordedInput], speed: float, stop: threading.Event) -> int:
    """Put every payload on the simulator's key at its recorded time / ``speed``; returns how many."""
    t0_wall = time.monotonic()
    first = inputs[0].sent_ns
    key = {p: keys.port_key("sim", p) for p in INPUT_PORTS}
    n = 0
    for r in inputs:
        due = t0_wall + (r.sent_ns - first) * 1e-9 / speed
        wait = due - time.monotonic()
        if wait > 0 and stop.wait(wait):
            break
        put(key[r.port], r.payload)
        n += 1
    return n


def event_rows(events: list) -> list[dict]:
    return [{"stamp_ns": e.stamp_ns, "person": e.person, "kind": e.kind, "name": e.name} for e in events]


def geo_period_s(attention: list) -> float:
    """GEO's measured assessment period: the median spacing of its attention messages' stamps."""
    import numpy as np

    stamps = np.array(sorted(a.stamp_ns for a in attention), dtype=np.int64)
    d = np.diff(stamps)
    d = d[d > 0]
    return float(np.median(d)) * 1e-9 if d.size else 1 / 30


def tolerance_s(*plays: dict) -> float:
    """Two GEO periods: nominal, or the slowest measured in ``plays``."""
    return max([STAMP_TOLERANCE_S, *(2 * p.get("geo_period_s", 0.0) for p in plays)])


def same_events(a: list[dict], b: list[dict], tolerance_s: float = STAMP_TOLERANCE_S) -> str | None:
    """None when two plays' events agree (same (person, kind, name) sequence, stamps within tolerance)."""
    ka = [(e["person"], e["kind"], e["name"]) for e in a]
    kb = [(e["person"], e["kind"], e["name"]) for e in b]
    if ka != kb:
        return f"event sequences differ: {ka} vs {kb}"
    for ea, eb in zip(a, b, strict=True):
        d = abs(ea["stamp_ns"] - eb["stamp_ns"]) * 1e-9
        if d > tolerance_s:
            return f"{ea['kind']} {ea['name']}: stamps differ by {d:.3f} s > {tolerance_s:.3f} s"
    return None


def play(
    rrd: Path,
    speed: float = 1.0,
    out: Path | None = None,
    scenario: str | None = None,
    settle_s: float = 1.5,
    quiet: bool = True,
    stop: threading.Event | None = None,
    startup_timeout_s: float = 90.0,
    viewer: str | None = None,
) -> dict:
    """Play ``rrd`` once through the components; returns events, attention count and inputs sent."""
    from shared_attention.interfaces.messages import Attention, AttentionEvent
    from shared_attention.runtime.client import Client
    from shared_attention.runtime.launcher import Launch

    if speed <= 0:
        raise ValueError(f"speed must be positive, got {speed}")
    stop = stop or threading.Event()
    inputs = read_inputs(rrd)
    rec_scenario, seed = session_scenario(rrd) if scenario is None else (scenario, 0)
    plays = out or (Path(rrd) if Path(rrd).is_dir() else Path(rrd).parent) / "plays"
    run_dir = plays / f"play-{time.strftime('%Y%m%d-%H%M%S')}-{time.monotonic_ns()}"
    live_viewer = None
    if viewer:
        from shared_attention.runtime.viewer import start_viewer

        live_viewer = start_viewer(viewer)
        if live_viewer.web_url:
            print(f"[play] web viewer: {live_viewer.web_url}", flush=True)
    age_s = max(0.0, (time.time_ns() - inputs[0].stamp_ns) * 1e-9) if inputs else 0.0
    launch = Launch(
        list(PLAY_COMPONENTS),
        run_dir,
        scenario=rec_scenario,
        seed=seed,
        quiet=quiet,
        viewer_url=live_viewer.url if live_viewer else None,
        stamp_window_s=age_s + 86_400.0,
    )  # the recorded stamps are as old as the recording
    client = None
    try:
        launch.start(startup_timeout_s)
        client = Client(launch.router)
        events = client.collect("geo", "events", AttentionEvent)
        attention = client.collect("geo", "attention", Attention)
        time.sleep(0.3)  # let the subscriptions reach the router
        sent = publish_inputs(lambda k, p: client.put_raw(k, p, source="sim"), inputs, speed, stop)
        stop.wait(settle_s)
        result = {
            "rrd": str(rrd),
            "speed": speed,
            "inputs": len(inputs),
            "sent": sent,
            "attention_messages": len(attention),
            "geo_period_s": geo_period_s(list(attention)),
            "events": event_rows(list(events)),
        }
    finally:
        if client is not None:
            client.close()
        procs = [c.proc for c in launch.children.values() if c.proc is not None]
        launch.stop()
        if live_viewer is not None:
            live_viewer.stop()
    result["run_dir"] = str(run_dir)
    result["reaped"] = all(p.returncode is not None for p in procs)
    return result


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
    from shared_attention.runtime.session import add_viewer_arguments

    p = CommandParser(prog="shared-attention play", description=SUMMARY)
    p.add_argument("rrd", type=Path, metavar="RUN_DIR|SESSION.rrd", help="the recording of a launch --record")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (2: twice as fast)")
    add_json_argument(p, "the play's result (counts and GEO's attention events)")
    p.add_argument(
        "--scenario", default=None, help="the scenario to play on (default: the session's, launch.json next to the rrd)"
    )
    p.add_argument("--out", type=Path, default=None, help="play run directories (default: next to the rrd)")
    add_viewer_arguments(p)
    args = p.parse_args(argv)
    with JsonOut(args.json) as out:
        return _play_main(args, out)


def _play_main(args, out) -> int:
    stop = threading.Event()
    stop_on_signals(stop)
    try:
        r = play(args.rrd, args.speed, args.out, args.scenario, stop=stop, viewer=args.viewer)
    except (OSError, ValueError, KeyError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = r["events"][0]["stamp_ns"] if r["events"] else 0
    print(
        f"[play] {r['sent']}/{r['inputs']} inputs at x{r['speed']:g}, {r['attention_messages']} attention "
        f"messages, {len(r['events'])} events:"
    )
    for e in r["events"]:
        print(f"  +{(e['stamp_ns'] - t0) * 1e-9:7.3f} s  {e['person']:<8} {e['kind']:<6} {e['name']}")
    out.write(r)
    return 0
