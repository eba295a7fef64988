"""GEO attention state machine: cone, dwell, hysteresis, ties, events."""

from __future__ import annotations

import numpy as np

from modules.geo.attention import AttentionConfig, AttentionState
from modules.geo.perspective import ElementAssessment

MS = 1_000_000


def el(eid: int, watch: float, angle_deg: float, fixed: bool = False) -> ElementAssessment:
    return ElementAssessment(
        eid,
        f"e{eid}",
        "obstacle" if fixed else "object",
        int(watch * 100),
        100,
        float(np.radians(angle_deg)),
        fixed,
    )


def run(state: AttentionState, frames, t0_ms: int = 0, dt_ms: int = 33):
    out = []
    for i, f in enumerate(frames):
        out.append(state.update((t0_ms + i * dt_ms) * MS, f))
    return out


def test_dwell_before_attention_and_start_event():
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.4))
    res = run(s, [[el(1, 1.0, 5)]] * 20)
    first = next(i for i, r in enumerate(res) if r.element_id == 1)
    assert 0.4 <= first * 0.033 < 0.45
    assert res[first - 1].candidates[0].dwell_progress < 1.0
    assert [e.kind for r in res for e in r.events] == ["start"]
    assert res[first].events[0].stamp_ns == first * 33 * MS


def test_invisible_outside_cone_and_fixed_are_never_attention():
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.1))
    res = run(s, [[el(1, 0.3, 2), el(2, 1.0, 20), el(3, 1.0, 1, fixed=True)]] * 20)
    assert all(r.element_id == -1 for r in res)


def test_tie_broken_by_smallest_angle():
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.2))
    res = run(s, [[el(1, 1.0, 9), el(2, 0.9, 3), el(3, 1.0, 6)]] * 15)
    assert res[-1].element_id == 2


def test_noise_does_not_flicker():
    rng = np.random.default_rng(0)
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.3))
    frames = []
    for i in range(120):
        w = 0.52 + rng.normal(0, 0.02)  # Watch hovering around mu
        a = 14.0 + rng.normal(0, 1.0)  # and the angle around the cone's edge
        frames.append([el(1, w, a)] if i % 17 else [])  # with one-frame drop-outs
    res = run(s, frames)
    events = [e for r in res for e in r.events]
    assert [e.kind for e in events] == ["start"]


def test_attention_ends_after_release_and_switches():
    cfg = AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.2, release_s=0.2)
    s = AttentionState(cfg)
    res = run(s, [[el(1, 1.0, 2), el(2, 1.0, 12)]] * 12)
    assert res[-1].element_id == 1
    res2 = run(s, [[el(1, 0.1, 2), el(2, 1.0, 12)]] * 20, t0_ms=12 * 33)
    kinds = [(e.kind, e.element_id) for r in res2 for e in r.events]
    assert kinds == [("end", 1), ("start", 2)]
    res3 = run(s, [[]] * 20, t0_ms=32 * 33)
    assert [(e.kind, e.element_id) for r in res3 for e in r.events] == [("end", 2)]
    assert res3[-1].element_id == -1
