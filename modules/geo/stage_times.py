"""Where GEO's share of the marker -> head target latency goes, per head target sent.

Three stages on the system clock (the one ``sent_ns`` is stamped with): ``hop``, from the head
pose's ``sent_ns`` (mocap_client published it) to GEO's receiving it; ``wait``, from receiving it
to the ``assess`` cycle that took it starting; ``decide``, from that start to the head target's
``sent_ns`` (the inputs applied, the person's view rendered and assessed, attention decided).
Their sum is the head target's ``sent_ns`` minus the head pose's. The last ``window`` head targets
are kept; ``info`` gives each stage's median and 95th percentile in ms, for the component's
``state`` port, where ``eval`` reads them (``geo_<stage>_median_ms`` / ``_p95_ms``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

STAGES = ("hop", "wait", "decide")


class StageTimes:
    def __init__(self, window: int = 900) -> None:
        self._rows: deque[tuple[int, int, int]] = deque(maxlen=window)
        self.added = 0  # head targets since the start (the window keeps the last ones)

    def add(self, pose_sent_ns: int, recv_ns: int, cycle_start_ns: int, target_sent_ns: int) -> None:
        """One head target: when its head pose was sent and received, when the cycle that took
        the pose started, when the target was sent. A pose sent by a clock-less source (0) counts
        from its receipt: hop 0."""
        sent = pose_sent_ns or recv_ns
        self._rows.append((recv_ns - sent, cycle_start_ns - recv_ns, target_sent_ns - cycle_start_ns))
        self.added += 1

    def __len__(self) -> int:
        return len(self._rows)

    def percentiles_ms(self) -> dict[str, tuple[float, float]]:
        """Each stage's (median, p95) in ms over the window; empty before the first target."""
        if not self._rows:
            return {}
        a = np.asarray(self._rows, dtype=np.float64) * 1e-6
        med, p95 = np.median(a, axis=0), np.percentile(a, 95, axis=0)
        return {s: (float(med[i]), float(p95[i])) for i, s in enumerate(STAGES)}

    def info(self) -> dict[str, str]:
        """``latency_<stage>_median_ms`` and ``_p95_ms`` as strings (the ``state`` port's info)."""
        out = {}
        for stage, (med, p95) in self.percentiles_ms().items():
            out[f"latency_{stage}_median_ms"] = f"{med:.3f}"
            out[f"latency_{stage}_p95_ms"] = f"{p95:.3f}"
        return out


def from_info(info: dict[str, str]) -> dict[str, float]:
    """``eval``'s keys (``geo_<stage>_median_ms``, ``geo_<stage>_p95_ms``) from a GEO state's
    info; a value that is missing or not a number is left out."""
    out = {}
    for stage in STAGES:
        for q in ("median", "p95"):
            try:
                out[f"geo_{stage}_{q}_ms"] = float(info[f"latency_{stage}_{q}_ms"])
            except (KeyError, ValueError):
                continue
    return out
