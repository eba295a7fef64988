"""GEO attention state machine: cone, dwell, hysteresis, ties, events."""

from __future__ import annotations

import numpy as np
from shared_attention.modules.geo.attention import AttentionConfig, AttentionState
from shared_attention.modules.geo.perspective import ElementAssessment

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


def test_a_neighbour_held_only_by_the_margins_does_not_take_over_when_the_gaze_sweeps_away():
    # the gaze leaves e1 (attended) toward the robot; e2 was a candidate the whole time (10 deg) and now
    # leaves the cone too: at 16 deg it is still held by the margin, but it must not become the attention
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.2, release_s=0.25))
    res = run(s, [[el(1, 1.0, 1), el(2, 0.8, 10)]] * 12)
    assert res[-1].element_id == 1
    sweep = [[el(2, 0.8, 16)], [el(2, 0.8, 19)], [el(2, 0.8, 23)], [], [], [], [], [], [], []]
    res2 = run(s, sweep, t0_ms=12 * 33)
    assert all(r.element_id in (1, -1) for r in res2)
    assert [(e.kind, e.element_id) for r in res2 for e in r.events] == [("end", 1)]
    # while strictly inside the cone it does take over from an attended element that left
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.2, release_s=0.25))
    run(s, [[el(1, 1.0, 1), el(2, 0.8, 10)]] * 12)
    assert run(s, [[el(2, 0.8, 12)]], t0_ms=12 * 33)[-1].element_id == 2


def test_one_noisy_sample_above_mu_earns_no_dwell_for_seconds_just_below_it():
    # Watch 0.49 against mu 0.5 (within the margin) for seconds, one frame at 0.51 among them: the robot in
    # random:5 at rest. Only the attentional object is held by the margins; nothing else dwells on them.
    s = AttentionState(AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.4))
    frames = [[el(1, 0.51 if i == 3 else 0.49, 2)] for i in range(60)] + [[el(1, 0.52, 2)]]
    res = run(s, frames)
    assert all(r.element_id == -1 for r in res)
