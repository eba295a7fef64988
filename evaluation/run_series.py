"""What a run's results page draws, kept in eval's JSON: the loop's latency samples and each
person's attention against the truth as named steps (``shared-attention report`` plots them; a
later ``report --from DIR`` redraws them from the JSON alone).

``latency_samples_ms``: ``sent_ns - stamp_ns`` of the valid head targets, marker frame -> head
target, in time order, at most ``MAX_LATENCY_SAMPLES`` (evenly thinned). ``attention_timeline``:
per person, the truth's and GEO's attended name at each change (``[t_s, name]``, seconds from the
first ground truth; ``"none"`` when nothing is attended).
"""

from __future__ import annotations

import numpy as np

#: the most latency samples a run keeps (a 30 s run has ~1,000 head targets a person)
MAX_LATENCY_SAMPLES = 2000
NONE = "none"


def latency_samples_ms(rec, limit: int = MAX_LATENCY_SAMPLES) -> list[float]:
    """The valid head targets' latency (ms) in stamp order, thinned evenly to at most ``limit``."""
    msgs = sorted((s.msg for s in rec.head_targets if s.msg.valid and s.msg.sent_ns), key=lambda m: m.stamp_ns)
    lat = np.array([(m.sent_ns - m.stamp_ns) * 1e-6 for m in msgs], dtype=float)
    if lat.size > limit:
        lat = lat[np.linspace(0, lat.size - 1, limit).round().astype(int)]
    return [round(float(v), 3) for v in lat]


def steps(stamped: list[tuple[int, str]], t0_ns: int) -> list[list]:
    """``(stamp_ns, name)`` in any order -> ``[t_s, name]`` at each change of name."""
    out: list[list] = []
    for stamp_ns, name in sorted(stamped):
        if not out or out[-1][1] != name:
            out.append([round((stamp_ns - t0_ns) * 1e-9, 3), name])
    return out


def attention_timeline(rec) -> dict[str, dict[str, list[list]]]:
    """person -> {"truth": steps, "geo": steps}; empty without ground truth."""
    truth = [s.msg for s in rec.truth]
    if not truth:
        return {}
    t0 = min(m.stamp_ns for m in truth)
    out = {}
    for person in sorted({m.person for m in truth}):
        out[person] = {
            "truth": steps([(m.stamp_ns, m.attended or NONE) for m in truth if m.person == person], t0),
            "geo": steps([(s.msg.stamp_ns, s.msg.name or NONE) for s in rec.attention if s.msg.person == person], t0),
        }
    return out


def run_series(rec) -> dict:
    """Both series of one run, as the keys of its summary."""
    return {"latency_samples_ms": latency_samples_ms(rec), "attention_timeline": attention_timeline(rec)}
