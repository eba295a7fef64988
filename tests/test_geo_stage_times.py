"""GEO's latency split (modules/geo/stage_times.py): what each stage measures, what eval reads."""

from __future__ import annotations

import pytest
from shared_attention.modules.geo.stage_times import StageTimes, from_info

MS = 1_000_000


def test_each_stage_is_the_time_between_its_two_events():
    st = StageTimes()
    for i in range(10):  # pose sent, received 0.5 ms later, cycle 1 ms later, target after 4 + i/10 ms
        t0 = (i + 1) * 33 * MS
        st.add(t0, t0 + MS // 2, t0 + 3 * MS // 2, t0 + 3 * MS // 2 + 4 * MS + i * MS // 10)
    p = st.percentiles_ms()
    assert p["hop"] == pytest.approx((0.5, 0.5))
    assert p["wait"] == pytest.approx((1.0, 1.0))
    assert p["decide"][0] == pytest.approx(4.45) and 4.8 < p["decide"][1] <= 4.9


def test_a_pose_from_a_source_without_a_send_time_has_no_hop():
    st = StageTimes()
    st.add(0, 10 * MS, 11 * MS, 15 * MS)
    assert st.percentiles_ms()["hop"] == (0.0, 0.0)


def test_the_window_keeps_the_last_targets_only():
    st = StageTimes(window=5)
    for i in range(20):
        st.add(MS, MS, MS, (101 if i < 15 else 2) * MS)
    assert len(st) == 5 and st.added == 20
    assert st.percentiles_ms()["decide"] == (1.0, 1.0)


def test_eval_reads_back_what_the_state_port_carries_and_skips_what_is_not_a_number():
    st = StageTimes()
    assert st.info() == {} and from_info(st.info()) == {}
    st.add(MS, 3 * MS, 4 * MS, 8 * MS)
    got = from_info(st.info())
    assert got == {
        "geo_hop_median_ms": 2.0,
        "geo_hop_p95_ms": 2.0,
        "geo_wait_median_ms": 1.0,
        "geo_wait_p95_ms": 1.0,
        "geo_decide_median_ms": 4.0,
        "geo_decide_p95_ms": 4.0,
    }
    bad = dict(st.info(), latency_wait_p95_ms="n/a")
    assert "geo_wait_p95_ms" not in from_info(bad) and "geo_wait_median_ms" in from_info(bad)
