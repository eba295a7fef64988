"""Measure NatNet stamps through the real client path: ``python -m tests.measure_natnet_stamps [N]``.

The spec-built NatNet 3.0 server of tests/test_mocap_natnet_spec.py (3 312 787 Hz clock, Y up, 120 Hz,
transmit 3 ms after mid-exposure) over loopback; prints how evenly the stamps are spaced and how far
they are from the true mid-exposure times.
"""

from __future__ import annotations

import sys

import numpy as np
from shared_attention.modules.mocap_client.sources.natnet import NatNetSource

from tests.test_mocap_natnet_spec import RATE_HZ, SpecServer, _run


def main(n: int = 1200) -> None:
    server = SpecServer()
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.5)
    try:
        got, sent = _run(server, src, n)
    finally:
        server.close()
    by = {f.frame_number: f for f in got}
    rows = np.array([(k, by[k].stamp_ns, t) for k, t, _ in sent if k in by], dtype=np.int64)
    gap = np.diff(rows[:, 1]) / np.diff(rows[:, 0]) - 1e9 / RATE_HZ
    err = rows[:, 1] - rows[:, 2]
    print(
        f"frames {len(rows)}/{n}; consecutive stamps 1/rate apart within {np.abs(gap).max() / 1e3:.1f} us; "
        f"stamp - true mid-exposure: median {np.median(err) / 1e3:.0f} us, worst {np.abs(err).max() / 1e3:.0f} us; "
        f"latency_ms {src.status['latency_ms']}; clock steps {src.clock.steps}"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1200)
