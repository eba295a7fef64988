"""Scores of a session against the simulator's ground truth.

Times are the messages' own ``stamp_ns`` (source times) so that processing delays do not blur
the comparison:

- a **phase** is a maximal run of ground truth with one gaze index and one attended object (or
  none) lasting at least ``min_phase_s``; it is correct when, over its last ``settle_tail_s``,
  GEO's attention equals the attended object and is shared (the robot looks at it and sees it),
  or is none when nothing is attended;
- **frame agreement** is the share of GEO's attention messages equal to the ground truth at their
  stamp, leaving out the ``dwell_s + grace_s`` after each ground-truth change (the dwell windows);
- **reaction time** runs from the start of a gaze shift (the ground truth's ``looking_at``
  changes) to the first shared attention on the newly attended object (``reaction_detail``
  also gives ``attention_s``, to GEO's first attention on it: the rest is the robot's head);
- **latency** is ``sent_ns - stamp_ns`` of the head targets: from the marker frame to the head
  target it causes, dwell excluded by construction.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Thresholds:
    dwell_s: float = 0.4
    grace_s: float = 0.6
    min_phase_s: float = 1.0
    settle_tail_s: float = 0.3


def score(rec, th: Thresholds = Thresholds()) -> dict:
    truth = sorted((s.msg for s in rec.truth), key=lambda m: m.stamp_ns)
    att = sorted((s.msg for s in rec.attention), key=lambda m: m.stamp_ns)
    out: dict = {"truth_samples": len(truth), "attention_samples": len(att),
                 "attention_events": len(rec.events)}
    lat = np.array([(s.msg.sent_ns - s.msg.stamp_ns) * 1e-6 for s in rec.head_targets if s.msg.valid])
    if lat.size:
        out["latency_median_ms"] = float(np.median(lat))
        out["latency_p95_ms"] = float(np.percentile(lat, 95))
    if not truth or not att:
        out.update(phases=0, phase_accuracy=0.0, frame_agreement=0.0)
        return out
    t_truth = [m.stamp_ns for m in truth]
    t_att = [m.stamp_ns for m in att]

    def truth_at(t_ns: int):
        i = bisect.bisect_right(t_truth, t_ns) - 1
        return truth[max(i, 0)]

    # phases
    phases, start = [], 0
    for i in range(1, len(truth) + 1):
        if i == len(truth) or (truth[i].phase, truth[i].attended) != (truth[start].phase, truth[start].attended):
            phases.append((truth[start].stamp_ns, truth[i - 1].stamp_ns, truth[start].attended))
            start = i
    results = []
    for t0, t1, attended in phases:
        if (t1 - t0) * 1e-9 < th.min_phase_s or t1 > t_att[-1]:
            continue  # too short to judge, or the session ended before GEO's view of its end
        lo = bisect.bisect_left(t_att, t1 - int(th.settle_tail_s * 1e9))
        hi = bisect.bisect_right(t_att, t1)
        tail = att[lo:hi] or att[max(0, hi - 1):hi]  # GEO's latest view of the phase's end
        ok = bool(tail) and all(a.name == attended and (a.shared or not attended) for a in tail)
        results.append({"start_s": (t0 - t_truth[0]) * 1e-9, "end_s": (t1 - t_truth[0]) * 1e-9,
                        "attended": attended or "none", "correct": ok,
                        "geo": tail[-1].name if tail else "?"})
    out["phases"] = len(results)
    out["phase_accuracy"] = float(np.mean([r["correct"] for r in results])) if results else 0.0
    out["phase_detail"] = results

    # frame agreement outside the dwell windows
    changes = [truth[i].stamp_ns for i in range(1, len(truth)) if truth[i].attended != truth[i - 1].attended]
    window = int((th.dwell_s + th.grace_s) * 1e9)
    agree = total = 0
    for a in att:
        j = bisect.bisect_right(changes, a.stamp_ns) - 1
        if j >= 0 and a.stamp_ns - changes[j] < window:
            continue
        if a.stamp_ns < t_truth[0] or a.stamp_ns > t_truth[-1]:
            continue
        total += 1
        agree += a.name == (truth_at(a.stamp_ns).attended or "")
    out["frame_agreement"] = agree / total if total else 0.0

    # reaction times
    reactions, detail = [], []
    for i in range(1, len(truth)):
        if truth[i].looking_at != truth[i - 1].looking_at:
            t_shift = truth[i].stamp_ns
            later = [m for m in truth[i:] if m.looking_at == truth[i].looking_at]
            target = next((m.attended for m in later if m.attended), "")
            if not target:
                continue
            k = bisect.bisect_left(t_att, t_shift)
            hit = next((a for a in att[k:] if a.name == target and a.shared), None)
            if hit is not None:
                reactions.append((hit.stamp_ns - t_shift) * 1e-9)
                seen = next(a for a in att[k:] if a.name == target)  # GEO's share of the reaction
                detail.append({"shift_s": (t_shift - truth[0].stamp_ns) * 1e-9, "target": target,
                               "from": truth[i - 1].looking_at, "attention_s": (seen.stamp_ns - t_shift) * 1e-9,
                               "reaction_s": reactions[-1]})
    if reactions:
        out["reaction_median_s"] = float(np.median(reactions))
        out["reaction_p95_s"] = float(np.percentile(reactions, 95))
    out["reactions"] = len(reactions)
    out["reaction_detail"] = detail
    return out
