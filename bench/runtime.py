"""Benchmark of the runtime's own overhead between processes on loopback, against raw Zenoh.

``shared-attention bench runtime [--count N] [--large-count N] [--burst N] [--large-burst N]
[--large-bytes B] [--rounds N] [--json FILE]``

Path measured, the same for both columns: the bench process (a Zenoh client) -> the launcher's
router (in the bench process, TCP on 127.0.0.1) -> an echo process (a Zenoh peer of the router, as
every component is) -> router -> the bench process.

- **ours**: the bench publishes through an ``OutPortBinding`` (encode), the ``Echo``
  component (bench/echo.py, its own process, started by ``Launch``) receives it on an in port (decode,
  validate), its triggered task republishes it on an out port, and an ``InPortBinding`` in the
  bench decodes and validates the echo. Services go through ``Client.call`` (JSON arguments,
  dispatch, typed reply).
- **raw**: the same bytes through a plain zenoh-python subscriber that puts them back, and a plain
  queryable that replies with them, in another process (``--serve-raw-echo``).

Small payloads are a two-joint ``JointState`` (about 100 B), large ones a ``StereoImages`` of two
mono images (about 100 kB). Round trips are sequential (one in flight); a burst sends N messages
back to back, at most ``--window`` unanswered (64; 0 = no limit, which overflows queues and
measures what survives), and counts the echoes (messages/s = echoes / (last echo - first send)).
The bursts come in ``--rounds`` rounds, ours and raw alternating; a rate is the median of a side's
rounds (one burst each side was at the mercy of the machine's state: 1.1x and 4.0x in two runs).
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import zenoh
from shared_attention.bench.echo import SENDER
from shared_attention.bench.timing import Goal, interleaved_ms, median, percentile
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.declaration import InPort, OutPort
from shared_attention.interfaces.messages import CameraInfo, Image, JointState, Pose, StereoImages
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.ports import InPortBinding, OutPortBinding
from shared_attention.runtime.ratelimit import RateLimitedLog

RAW_PING, RAW_PONG, RAW_SRV, RAW_ALIVE = "bench/raw/ping", "bench/raw/pong", "bench/raw/srv", "bench/raw/alive"
#: Message ids ride in ``stamp_ns`` above this (now, at import): inputs stamped far from the clock are
#: refused at the boundary (interfaces/codec.py).
ID_EPOCH_NS = time.time_ns()
#: What our runtime may add to raw Zenoh, per case: at most twice its time, or half its rate.
GOAL_RATIO = Goal(2.0, unit="x")
#: And a round trip's 99th percentile through our runtime.
GOAL_P99_MS = Goal(2.0, unit=" ms")


# --- payloads -------------------------------------------------------------------------------------


def small_message(i: int) -> JointState:
    return JointState(
        stamp_ns=ID_EPOCH_NS + i, names=["pan", "tilt"], position_rad=[0.1, -0.2], velocity_rad_s=[0.0, 0.0]
    )


def large_message(i: int, n_bytes: int) -> StereoImages:
    """A stereo pair of square mono images whose two images hold about ``n_bytes`` together."""
    side = max(1, int((n_bytes / 2) ** 0.5))
    img = Image(camera="left", width=side, height=side, encoding="mono8", data=bytes(side * side))
    info = CameraInfo(
        camera="left",
        width=side,
        height=side,
        K=(500.0, 0, side / 2, 0, 500.0, side / 2, 0, 0, 1.0),
        T_head_camera=Pose((0.0, 0.05, 0.1), (0.0, 0.0, 0.0, 1.0)),
    )
    return StereoImages(stamp_ns=ID_EPOCH_NS + i, left=img, right=img, left_info=info, right_info=info)


# --- measurement ------------------------------------------------------------------------------------


class Echoes:
    """Collects the ids of echoed messages (from Zenoh threads) for one sender."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.ids: set[int] = set()
        self.count = 0
        self.last_ns = 0

    def got(self, ident: int) -> None:
        t = time.perf_counter_ns()
        with self.cond:
            self.ids.add(ident)
            self.count += 1
            self.last_ns = t
            self.cond.notify_all()

    def reset(self) -> None:
        with self.cond:
            self.ids.clear()
            self.count = 0

    def wait_id(self, ident: int, timeout_s: float) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: ident in self.ids, timeout_s)

    def wait_count(self, n: int, timeout_s: float) -> int:
        with self.cond:
            self.cond.wait_for(lambda: self.count >= n, timeout_s)
            return self.count


def round_trips(
    send: Callable[[int], None], echoes: Echoes, n: int, first_id: int, timeout_s: float = 2.0
) -> tuple[list[float], int]:
    """``n`` sequential round trips; returns their times in ms and how many got no echo."""
    times, lost = [], 0
    for k in range(n):
        ident = first_id + k
        t0 = time.perf_counter_ns()
        send(ident)
        if echoes.wait_id(ident, timeout_s):
            times.append((time.perf_counter_ns() - t0) / 1e6)
        else:
            lost += 1
    echoes.reset()
    return times, lost


def burst(
    send: Callable[[int], None], echoes: Echoes, n: int, first_id: int, window: int = 0, settle_s: float = 1.0
) -> tuple[float, int]:
    """Send ``n`` back to back, at most ``window`` unanswered at a time (0: no limit);
    returns (echoes per second, echoes received)."""
    echoes.reset()
    t0 = time.perf_counter_ns()
    for k in range(n):
        if window and k >= window:
            echoes.wait_count(k - window + 1, settle_s)
        send(first_id + k)
    got = 0
    while True:  # until all came back or nothing more arrives for settle_s
        before = got
        got = echoes.wait_count(n, settle_s)
        if got >= n or got == before:
            break
    with echoes.cond:
        got, last = echoes.count, echoes.last_ns
    echoes.reset()
    rate = got / ((last - t0) / 1e9) if got and last > t0 else 0.0
    return rate, got


@dataclass
class Row:
    case: str
    payload: str
    payload_bytes: int
    n: int
    ours_median_ms: float | None = None
    ours_p99_ms: float | None = None
    raw_median_ms: float | None = None
    raw_p99_ms: float | None = None
    ours_msgs_s: float | None = None
    raw_msgs_s: float | None = None
    ours_received: int | None = None
    raw_received: int | None = None
    lost: int = 0

    @property
    def meets_goal(self) -> bool | None:
        """The ratio within ``GOAL_RATIO`` and, for round trips, our p99 within ``GOAL_P99_MS``."""
        ok = GOAL_RATIO.met(self.ratio)
        if ok and self.ours_p99_ms is not None:
            ok = GOAL_P99_MS.met(self.ours_p99_ms)
        return ok

    @property
    def goal(self) -> str:
        return GOAL_RATIO.text() if self.ours_p99_ms is None else f"{GOAL_RATIO.text()}, p99 {GOAL_P99_MS.text()}"

    @property
    def ratio(self) -> float | None:
        if self.ours_median_ms and self.raw_median_ms:
            return self.ours_median_ms / self.raw_median_ms
        if self.ours_msgs_s and self.raw_msgs_s:
            return self.raw_msgs_s / self.ours_msgs_s
        return None


def _stats(times: list[float]) -> tuple[float | None, float | None]:
    return median(times), percentile(times, 99)


# --- the raw echo process ------------------------------------------------------------------------


def serve_raw_echo(router: str) -> int:
    """A plain zenoh-python echo: what our ports and services add is measured against this."""
    from shared_attention.runtime.zenoh_session import open_component

    session = open_component(router)  # the same kind of session as the echo component's
    pub = session.declare_publisher(RAW_PONG)
    sub = session.declare_subscriber(RAW_PING, lambda s: pub.put(s.payload))
    qbl = session.declare_queryable(RAW_SRV, lambda q: q.reply(q.key_expr, q.payload if q.payload is not None else b""))
    token = session.liveliness().declare_token(RAW_ALIVE)
    stop = threading.Event()
    import signal

    from shared_attention.runtime.stop_signals import stop_on_signals

    stop_on_signals(stop, (signal.SIGTERM,))
    while not stop.wait(0.2):
        pass
    for item in (token, qbl, sub, pub):
        item.undeclare()
    session.close()
    os._exit(0)


def _start_raw_echo(router: str, session: zenoh.Session, timeout_s: float = 20.0) -> subprocess.Popen:
    from shared_attention.runtime.launcher import _child_setup

    seen = threading.Event()
    watch = session.liveliness().declare_subscriber(RAW_ALIVE, lambda s: seen.set(), history=True)
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared_attention.bench.runtime", "--serve-raw-echo", router],
        stdin=subprocess.DEVNULL,
        preexec_fn=lambda: _child_setup(0),
        env=dict(
            os.environ,
            PYTHONPATH=os.pathsep.join(
                filter(None, [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH")])
            ),
        ),
    )
    ok = seen.wait(timeout_s)
    watch.undeclare()
    if not ok:
        proc.kill()
        raise RuntimeError(f"raw echo process not alive after {timeout_s:.0f} s")
    return proc


# --- the benchmark ----------------------------------------------------------------------------------


def _warm(send: Callable[[int], None], echoes: Echoes, first_id: int, timeout_s: float = 10.0) -> None:
    """Send until an echo comes back: subscriptions take a moment to propagate through the router."""
    end = time.monotonic() + timeout_s
    ident = first_id
    while time.monotonic() < end:
        send(ident)
        if echoes.wait_id(ident, 0.1):
            round_trips(send, echoes, 20, ident + 1)
            return
        ident += 1
    raise RuntimeError("no echo came back: is the echo process subscribed?")


@dataclass
class Stream:
    """One way to send a numbered message of ``nbytes`` and to see its echo come back."""

    nbytes: int
    send: Callable[[int], None]
    echoes: Echoes


class Loopback:
    """The measured set-up: the echo component (ours) and the raw echo process, both behind the
    launcher's router, and this process's client session with its ports on both."""

    def __init__(self, run_dir: Path, large_bytes: int):
        self.launch = Launch(
            ["echo"], run_dir, spec={"echo": "shared_attention.bench.echo:Echo"}, record_rrd=False, quiet=True
        )
        self.large_bytes = large_bytes
        self.client: Client | None = None
        self.raw_proc: subprocess.Popen | None = None
        self._closers: list[Callable[[], None]] = []

    def __enter__(self) -> Loopback:
        try:
            self.launch.start(timeout_s=30)
            self.client = Client(self.launch.router)
            self.raw_proc = _start_raw_echo(self.launch.router, self.client.session)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        for close in reversed(self._closers):
            close()
        if self.raw_proc is not None:
            self.raw_proc.terminate()
            try:
                self.raw_proc.wait(5)
            except subprocess.TimeoutExpired:
                self.raw_proc.kill()
        if self.client is not None:
            self.client.close()
        self.launch.stop()

    def ours(self) -> tuple[Stream, Stream]:
        """Small and large messages through our out port, the echo component and our in port."""
        s = self.client.session
        log = RateLimitedLog(logging.getLogger("bench"))
        small, large = Echoes(), Echoes()
        out_small = OutPortBinding(s, SENDER, OutPort("ping", JointState))
        out_large = OutPortBinding(s, SENDER, OutPort("images", StereoImages))
        in_small = InPortBinding(
            s, InPort("pong", JointState, "echo/pong"), log, lambda m: small.got(m.stamp_ns - ID_EPOCH_NS), None
        )
        in_large = InPortBinding(
            s,
            InPort("images_echo", StereoImages, "echo/images_echo"),
            log,
            lambda m: large.got(m.stamp_ns - ID_EPOCH_NS),
            None,
        )
        in_small.ready = in_large.ready = True
        self._closers += [p.close for p in (in_small, in_large, out_small, out_large)]
        template = large_message(0, self.large_bytes)

        def send_large(i: int) -> None:
            template.stamp_ns = ID_EPOCH_NS + i
            out_large.publish(template)

        return (
            Stream(len(encode(small_message(1))), lambda i: out_small.publish(small_message(i)), small),
            Stream(len(encode(large_message(1, self.large_bytes))), send_large, large),
        )

    def raw(self, nbytes: tuple[int, ...]) -> tuple[Stream, ...]:
        """The same byte counts through plain zenoh-python, the message id in the first 8 bytes."""
        s = self.client.session
        echoes = Echoes()
        pub = s.declare_publisher(RAW_PING)
        sub = s.declare_subscriber(
            RAW_PONG, lambda smp: echoes.got(int.from_bytes(smp.payload.to_bytes()[:8], "little"))
        )
        self._closers += [pub.undeclare, sub.undeclare]

        def sender(fill: bytes) -> Callable[[int], None]:
            return lambda i: pub.put(i.to_bytes(8, "little") + fill)

        return tuple(Stream(n, sender(bytes(n - 8)), echoes) for n in nbytes)

    def ours_call(self, blob: str) -> None:
        if self.client.call("echo", "echo", {"blob": blob}) != blob:
            raise RuntimeError("the echo component answered something else")

    def raw_call(self, payload: bytes) -> None:
        replies = [r for r in self.client.session.get(RAW_SRV, payload=payload, timeout=5.0) if r.ok is not None]
        if not replies or len(replies[0].ok.payload.to_bytes()) != len(payload):
            raise RuntimeError("the raw echo answered something else")


def port_rows(
    label: str, ours: Stream, raw: Stream, n: int, n_burst: int, window: int, ids: itertools.count, rounds: int = 5
) -> list[Row]:
    """Sequential round trips, ours and raw in turn; then ``n_burst`` messages each in ``rounds``
    bursts, ours and raw alternating, so that a change of the machine's state falls on both sides
    (a rate is the median of its rounds)."""
    ours_t, lost_o = round_trips(ours.send, ours.echoes, n, next_ids(ids, n))
    raw_t, lost_r = round_trips(raw.send, raw.echoes, n, next_ids(ids, n))
    trip = Row("port round trip", label, ours.nbytes, n, lost=lost_o + lost_r)
    trip.ours_median_ms, trip.ours_p99_ms = _stats(ours_t)
    trip.raw_median_ms, trip.raw_p99_ms = _stats(raw_t)
    per_round = max(1, n_burst // rounds)
    rates: dict[str, list[float]] = {"ours": [], "raw": []}
    got = {"ours": 0, "raw": 0}
    for _ in range(rounds):
        for side, stream in (("ours", ours), ("raw", raw)):
            rate, echoed = burst(stream.send, stream.echoes, per_round, next_ids(ids, per_round), window)
            rates[side].append(rate)
            got[side] += echoed
            time.sleep(0.05)  # let the queues empty between two bursts
    return [
        trip,
        Row(
            "port burst",
            label,
            ours.nbytes,
            per_round * rounds,
            ours_msgs_s=median(rates["ours"]),
            raw_msgs_s=median(rates["raw"]),
            ours_received=got["ours"],
            raw_received=got["raw"],
        ),
    ]


def service_row(lb: Loopback, label: str, size: int, n: int) -> Row:
    blob = "x" * size
    nbytes = len(json.dumps({"blob": blob}).encode())
    payload = bytes(nbytes)
    ours_t, raw_t = interleaved_ms([partial(lb.ours_call, blob), partial(lb.raw_call, payload)], n, warm=20)
    row = Row("service round trip", label, nbytes, n)
    row.ours_median_ms, row.ours_p99_ms = _stats(ours_t)
    row.raw_median_ms, row.raw_p99_ms = _stats(raw_t)
    return row


def next_ids(ids: itertools.count, n: int) -> int:
    """The first of ``n`` fresh message ids."""
    first = next(ids)
    for _ in range(n - 1):
        next(ids)
    return first


def run(args: argparse.Namespace) -> list[Row]:
    with (
        tempfile.TemporaryDirectory(prefix="sa-bench-") as tmp,
        Loopback(Path(args.run_dir or tmp), args.large_bytes) as lb,
    ):
        small, large = lb.ours()
        raw_small, raw_large = lb.raw((small.nbytes, large.nbytes))
        ids = itertools.count(1000)
        for st in (small, large, raw_small):
            _warm(st.send, st.echoes, next_ids(ids, 10_000))
        rows = [
            *port_rows("small", small, raw_small, args.count, args.burst, args.window, ids, args.rounds),
            *port_rows("large", large, raw_large, args.large_count, args.large_burst, args.window, ids, args.rounds),
        ]
        rows += [
            service_row(lb, "small", 100, args.count),
            service_row(lb, "large", args.large_bytes, args.large_count),
        ]
    return rows


def layers(repeat: int = 5) -> list[dict]:
    """In one process, no Zenoh link: what each layer of a port costs per message (us, best of
    ``repeat`` timeit runs): the encode, ZBytes -> bytes, msgspec's typed decode, the finite and
    quaternion check as it was (a walk with a path string per element) and as it is now (one
    plan per type, sums of float sequences), and the whole ``decode``."""
    import timeit

    from shared_attention.interfaces import codec

    out = []
    for label, msg, t, n in (
        ("small", small_message(1), JointState, 20000),
        ("large", large_message(1, 100_000), StereoImages, 2000),
    ):
        data = codec.encode(msg)
        z = zenoh.ZBytes(data)
        cases = {
            "encode": lambda m=msg: codec.encode(m),
            "ZBytes.to_bytes": lambda z=z: z.to_bytes(),
            "msgspec decode": lambda d=data, t=t: codec._decoders[t].decode(d),
            "finite check, exact walk (before)": lambda m=msg: codec._check_finite(m, "$"),
            "finite check, per-type plan (now)": lambda m=msg: codec._finite_fast(m),
            "decode (all of it, now)": lambda d=data, t=t: codec.decode(d, t),
        }
        for name, fn in cases.items():
            us = min(timeit.repeat(fn, number=n, repeat=repeat)) / n * 1e6
            out.append({"payload": f"{label} {_size(len(data))}", "layer": name, "us": round(us, 2)})
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _size(n: int) -> str:
    return f"{n} B" if n < 10_000 else f"{n / 1000:.0f} kB"


def _goal(r: Row) -> str:
    meets = "-" if r.meets_goal is None else ("yes" if r.meets_goal else "NO")
    return f"  {r.goal:<22}{meets:>5}"


def table(rows: list[Row], window: int = 0) -> str:
    lines = [
        "runtime overhead on loopback, separate processes: bench -> router -> echo process -> router -> bench",
        "ours = our ports (encode, decode, validate, triggered task) and Client.call; raw = plain zenoh-python",
        "",
        f"{'case':<20}{'payload':>14}{'n':>7}  {'ours median':>11}{'p99':>8}  {'raw median':>10}{'p99':>8}"
        f"  {'ratio':>6}  {'goal':<22}{'meets':>5}",
    ]
    for r in rows:
        if r.ours_msgs_s is None:
            lines.append(
                f"{r.case:<20}{r.payload + ' ' + _size(r.payload_bytes):>14}{r.n:>7}  "
                f"{_fmt(r.ours_median_ms, '.3f'):>8} ms{_fmt(r.ours_p99_ms, '.3f'):>8}  "
                f"{_fmt(r.raw_median_ms, '.3f'):>7} ms{_fmt(r.raw_p99_ms, '.3f'):>8}  "
                f"{_fmt(r.ratio, '.2f'):>5}x{_goal(r)}" + (f"  ({r.lost} lost)" if r.lost else "")
            )
    head = f"burst (window {window or 'none'})"
    lines += [
        "",
        f"{head:<20}{'payload':>14}{'sent':>7}  {'ours msg/s':>11}{'echoed':>8}  {'raw msg/s':>10}"
        f"{'echoed':>8}  {'ratio':>6}  {'goal':<22}{'meets':>5}",
    ]
    for r in rows:
        if r.ours_msgs_s is not None:
            lines.append(
                f"{r.case:<20}{r.payload + ' ' + _size(r.payload_bytes):>14}{r.n:>7}  "
                f"{r.ours_msgs_s:>11.0f}{r.ours_received:>8}  {r.raw_msgs_s:>10.0f}{r.raw_received:>8}  "
                f"{_fmt(r.ratio, '.2f'):>5}x{_goal(r)}"
            )
    lines += ["", "ratio: ours / raw for times, raw / ours for rates (1.0 = no overhead)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench runtime",
        description="The runtime's own overhead between processes on loopback, against raw Zenoh.",
    )
    p.add_argument("--count", type=int, default=2000, help="round trips with small payloads (and service calls)")
    p.add_argument("--large-count", type=int, default=300, help="round trips with large payloads")
    p.add_argument("--burst", type=int, default=20000, help="small messages sent back to back")
    p.add_argument("--large-burst", type=int, default=1000, help="large messages sent back to back")
    p.add_argument(
        "--window",
        type=int,
        default=64,
        help="most burst messages unanswered at a time (0: no limit, the queues overflow and drop)",
    )
    p.add_argument("--large-bytes", type=int, default=100_000, help="image bytes of a large payload")
    p.add_argument(
        "--rounds", type=int, default=5, help="bursts per side, ours and raw alternating (a rate: their median)"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer messages (--count 400 --large-count 100 --burst 3000 --large-burst 500), for the CI guard",
    )
    add_json_argument(p, "the rows")
    p.add_argument("--run-dir", type=Path, default=None, help="keep the echo component's logs here")
    p.add_argument("--layers", action="store_true", help="only the cost of each layer per message, in this process")
    p.add_argument("--serve-raw-echo", metavar="ROUTER", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    with JsonOut(args.json) as out:
        return _main(args, p, out)


def _main(args: argparse.Namespace, p: argparse.ArgumentParser, out: JsonOut) -> int:
    if args.serve_raw_echo:
        return serve_raw_echo(args.serve_raw_echo)
    if args.layers:
        print(f"{'payload':<14}{'layer':<36}{'us':>9}")
        for r in layers():
            print(f"{r['payload']:<14}{r['layer']:<36}{r['us']:>9.2f}")
        return 0
    if args.quick:
        args.count, args.large_count, args.burst, args.large_burst = 400, 100, 3000, 500
    for name in ("count", "large_count", "burst", "large_burst", "large_bytes", "rounds"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.window < 0:
        p.error("--window must be >= 0")
    rows = run(args)
    print(table(rows, args.window))
    out.write([{**asdict(r), "ratio": r.ratio, "goal": r.goal, "meets_goal": r.meets_goal} for r in rows])
    return 0


if __name__ == "__main__":
    sys.exit(main())
