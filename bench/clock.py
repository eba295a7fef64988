"""``shared-attention bench clock``: what the clock correction of several machines costs on one.

Rows (interleaved medians of blocks of ``--n`` calls, ns per call): ``time.time_ns()`` itself,
the clock's ``now_ns()`` without any correction support, as it is now on one machine (no correction),
with a correction set (a deployment), and the ``publish`` header step with and without a
``TimeSync`` (the quality flag), plus the encoded size of a HeadPose (the flag adds one field to every message).
"""

from __future__ import annotations

import sys
import time

from shared_attention.bench.timing import interleaved_medians_ms
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.messages import HeadPose, Pose
from shared_attention.runtime.cli_args import CommandParser
from shared_attention.runtime.clock import Clock


class _Sync:
    ok = True


class _ClockBefore:
    """The clock's ``now_ns`` without correction support, for the comparison row."""

    def __init__(self, epoch_ns: int, scale: float = 1.0):
        self.epoch_ns, self.scale = epoch_ns, scale

    def now_ns(self) -> int:
        if self.scale == 1.0:
            return time.time_ns()
        return self.epoch_ns + int((time.time_ns() - self.epoch_ns) * self.scale)


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench clock", description="What the clock correction of several machines costs on one."
    )
    p.add_argument("--n", type=int, default=20000, help="calls per block")
    p.add_argument("--repeat", type=int, default=15, help="interleaved blocks")
    a = p.parse_args(argv)
    plain, corrected = Clock(time.time_ns()), Clock(time.time_ns(), skew_ns=250_000_000)
    corrected.set_correction(-250_000_000)
    msg = HeadPose(
        person="p",
        T_world_head=Pose((0.0, 0.0, 1.5), (0.0, 0.0, 0.0, 1.0)),
        gaze_origin_m=(0.1, 0, 0),
        gaze_dir=(1.0, 0.0, 0.0),
        rms_mm=0.5,
        markers_used=4,
    )
    sync = _Sync()

    def block(fn):
        def run():
            for _ in range(a.n):
                fn()

        return run

    def header(ts):
        def step():
            msg.sent_ns = plain.now_ns()
            if ts is not None:
                msg.clock_unsynced = not ts.ok

        return step

    rows = [
        ("time.time_ns()", time.time_ns),
        ("Clock.now_ns, no correction support", _ClockBefore(time.time_ns()).now_ns),
        ("Clock.now_ns, one machine", plain.now_ns),
        ("Clock.now_ns, corrected", corrected.now_ns),
        ("publish header, no TimeSync", header(None)),
        ("publish header, TimeSync", header(sync)),
    ]
    medians = interleaved_medians_ms([block(fn) for _, fn in rows], a.repeat)
    print(f"{'what':<32}{'ns/call':>10}")
    for (name, _), ms in zip(rows, medians, strict=True):
        print(f"{name:<32}{ms * 1e6 / a.n:>10.1f}")
    print(f"{'HeadPose encoded, bytes':<32}{len(encode(msg)):>10d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
