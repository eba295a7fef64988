"""clock_map.ClockMap: a server tick clock mapped onto ours through random network delays, with drift,
and a server restart."""

from __future__ import annotations

import numpy as np
from shared_attention.modules.mocap_client.clock_map import ClockMap

HZ = 3_312_787
RATE = 120.0


def _stream(n: int, drift_ppm: float, seed: int = 0, boot_s: float = 86_400.0, t0_ns: int = 1_765_000_000 * 10**9):
    """Frames: (mid-exposure tick, transmit tick, received ns, true mid-exposure ns on our clock)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        true_mid_ns = t0_ns + int(i * 1e9 / RATE)
        server_s = boot_s + (true_mid_ns - t0_ns) * 1e-9 * (1 + drift_ppm * 1e-6)  # the server's clock runs fast
        mid = int(server_s * HZ)
        tx = mid + int(0.004 * HZ)  # Motive transmits 4 ms after mid-exposure
        delay_ns = 50_000 + rng.exponential(300_000) + (5e6 if rng.random() < 0.02 else 0)  # net + hiccups
        received = true_mid_ns + 4_000_000 + int(delay_ns)
        out.append((mid, tx, received, true_mid_ns))
    return out


def test_stamps_follow_mid_exposure_through_jitter_and_drift():
    cm = ClockMap(HZ)
    stamps, truth = [], []
    for mid, tx, rx, true_mid in _stream(120 * 60, drift_ppm=80.0):
        cm.update(tx, rx, mid)
        stamps.append(cm.to_system_ns(mid))
        truth.append(true_mid)
    s, t = np.array(stamps, dtype=np.int64), np.array(truth, dtype=np.int64)
    gaps = np.diff(s) - 1e9 / RATE
    assert np.max(np.abs(gaps)) < 0.1e6  # consecutive stamps 1/rate apart within 0.1 ms, throughout
    err = (s - t)[120 * 10 :]  # after 10 s
    assert np.all(err > 0) and np.max(err) < 0.3e6, f"{np.max(err) / 1e6:.3f} ms"  # the 50 us floor + a bit
    assert abs(cm.drift_ppm + 80.0) < 10.0  # our clock loses 80 ppm against the server's
    assert cm.steps == 1


def test_a_server_restart_steps_the_offset():
    cm = ClockMap(HZ)
    first = _stream(600, 0.0)
    for _, tx, rx, _ in first:
        cm.update(tx, rx)
    again = _stream(600, 0.0, boot_s=5.0, t0_ns=first[-1][2] + 10**9)  # its clock starts again at 5 s
    for _, tx, rx, _ in again:
        cm.update(tx, rx)
    assert cm.steps == 2
    mid, _, _, true_mid = again[-1]
    assert 0 < cm.to_system_ns(mid) - true_mid < 1e6


def test_the_drift_line_kept_between_chunk_changes_is_the_line_fitted_anew():
    """The estimate refits its line only when a chunk minimum changes: after every frame it equals
    a fit of the chunks as they are then (lowered minima, new chunks, the window sliding)."""
    cm = ClockMap(HZ)
    checked = 0
    for mid, tx, rx, _ in _stream(120 * 40, drift_ppm=-40.0, seed=3):
        cm.update(tx, rx, mid)
        if len(cm._chunks) >= 3 and mid % 7 == 0:
            ts = np.array([c[0] for c in cm._chunks])
            off = np.array([c[1] for c in cm._chunks])
            slope, icpt = np.polyfit(ts - ts[-1], off, 1)
            icpt += float(np.min(off - (slope * (ts - ts[-1]) + icpt)))
            t_s = cm.seconds(mid)
            assert cm.estimate_ns(t_s) == float(icpt + slope * (t_s - ts[-1]))
            assert cm.drift_ppm == float(slope * 1e-3)
            checked += 1
    assert checked > 100
