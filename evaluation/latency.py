"""Where the end-to-end latency goes: ``sent_ns - stamp_ns`` at each stage of the marker path.

The marker frame's ``stamp_ns`` is carried by the head pose (mocap_client) and then by the head
target (geo), so ``sent_ns - stamp_ns`` of each is the latency from the marker frame to that
stage's output. GEO's share, the head target's ``sent_ns`` minus its head pose's, is split by
GEO itself (modules/geo/stage_times.py: the hop to GEO, the wait for its cycle, the decision) and
read from its ``state`` port at the end of a session.
"""

from __future__ import annotations

import numpy as np
from shared_attention.modules.geo.stage_times import from_info


def stage_latencies_ms(rec) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, samples in (("head_pose", rec.head_poses), ("head_target", rec.head_targets)):
        lat = np.array(
            [
                (s.msg.sent_ns - s.msg.stamp_ns) * 1e-6
                for s in samples
                if getattr(s.msg, "valid", True) and s.msg.sent_ns and s.msg.stamp_ns
            ]
        )
        if lat.size:
            out[f"{name}_latency_median_ms"] = float(np.median(lat))
            out[f"{name}_latency_p95_ms"] = float(np.percentile(lat, 95))
    return out


def geo_stage_latencies_ms(client, timeout_s: float = 2.0) -> dict[str, float]:
    """``geo_<hop|wait|decide>_<median|p95>_ms`` over GEO's last head targets (its window: 900),
    from its ``state`` port; empty when GEO does not answer or has sent no head target yet."""
    try:
        state = client.state("geo", timeout_s)
    except Exception:  # a session's summary never fails for a diagnostic
        return {}
    return from_info(state.info) if state is not None else {}
