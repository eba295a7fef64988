"""Where the end-to-end latency goes: ``sent_ns - stamp_ns`` at each stage of the marker path.

The marker frame's ``stamp_ns`` is carried by the head pose (mocap_client) and then by the head
target (geo), so ``sent_ns - stamp_ns`` of each is the latency from the marker frame to that
stage's output; the difference of the two medians is GEO's share (queueing + assessment).
"""

from __future__ import annotations

import numpy as np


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
