"""Resident memory of a process logging to a rerun file, with and without rerun's footer manifest.

    shared-attention bench rerun_memory [--duration 300] [--rows-per-s 1000] [--footer] [--purge-delay-ms MS]

Logs ``--rows-per-s`` scalar rows a second (10 entities) to a file in a temporary folder, flushing
every 2 s as the components do, samples the RSS every 5 s and prints its least-squares slope after
the first 20 s. One process per run: compare a run with ``--footer`` and one without, or one with
``--purge-delay-ms 0`` (``MIMALLOC_PURGE_DELAY``: how long rerun's allocator, mimalloc, keeps freed
pages before it returns them; what the components run with, runtime/recording.py) and one without.
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
from shared_attention.runtime.cli_args import CommandParser


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024 / 1e6
    return float("nan")


def run(seconds: float, rows_per_s: float, footer: bool, purge_delay_ms: int | None = None) -> dict:
    if purge_delay_ms is not None:  # read by mimalloc when rerun's library loads
        os.environ["MIMALLOC_PURGE_DELAY"] = str(int(purge_delay_ms))
    import rerun as rr

    with tempfile.TemporaryDirectory() as d:
        stream = rr.RecordingStream("bench_rerun_memory", recording_id="bench")
        stream.save(str(Path(d) / "bench.rrd"), write_footer=footer)
        period = 10 / rows_per_s
        t0 = time.monotonic()
        next_t, next_flush, next_sample, i = t0, t0 + 2.0, t0, 0
        samples: list[tuple[float, float]] = []
        while (now := time.monotonic()) - t0 < seconds:
            stream.set_time("time", timestamp=time.time())
            for k in range(10):
                stream.log(f"value/{k}", rr.Scalars(float(i)))
            i += 1
            if now >= next_flush:
                stream.flush()
                next_flush += 2.0
            if now >= next_sample:
                samples.append((now - t0, rss_mb()))
                next_sample += 5.0
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        stream.flush()
    t = np.array([s for s in samples if s[0] >= 20.0])
    slope = float(np.polyfit(t[:, 0] / 60.0, t[:, 1], 1)[0]) if len(t) >= 3 else float("nan")
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "footer": footer,
        "purge_delay_ms": os.environ.get("MIMALLOC_PURGE_DELAY", "default"),
        "rows": i * 10,
        "seconds": seconds,
        "rss_start_mb": round(float(t[0, 1]), 1),
        "rss_end_mb": round(float(t[-1, 1]), 1),
        "slope_mb_min": round(slope, 3),
        "slope_mb_h": round(slope * 60, 1),
        "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
    }


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench rerun_memory",
        description="Resident memory of a process logging to a rerun file, with and without the footer.",
    )
    p.add_argument("--duration", type=float, default=300.0, help="seconds of logging")
    p.add_argument("--rows-per-s", type=float, default=1000.0, help="scalar rows logged a second")
    p.add_argument("--footer", action="store_true", help="write rerun's footer (the manifest kept in memory)")
    p.add_argument("--purge-delay-ms", type=int, default=None, help="MIMALLOC_PURGE_DELAY for this run")
    a = p.parse_args(argv)
    print(run(a.duration, a.rows_per_s, a.footer, a.purge_delay_ms))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
