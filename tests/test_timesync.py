"""The NTP-style offset estimator (runtime/timesync.py) and the clock's correction, without Zenoh."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.runtime.clock import Clock, clock_test_offset_ns
from shared_attention.runtime.timesync import (
    DRIFT_PPM,
    FLOOR_NS,
    OffsetEstimator,
    check_exchange,
    decode_reply,
    decode_request,
    delay_ns,
    encode_reply,
    encode_request,
    offset_ns,
)

MS = 1_000_000


def simulate(true_offset_ns, out_ns, back_ns, t_client_ns, handling_ns=50_000):
    """The four timestamps of one exchange sent at ``t_client_ns`` (client clock) when the server's
    clock is ``true_offset_ns`` ahead and the two ways take ``out_ns`` and ``back_ns``."""
    t1 = int(t_client_ns)
    t2 = int(t1 + true_offset_ns + out_ns)
    t3 = t2 + handling_ns
    t4 = int(t3 - true_offset_ns + back_ns)
    return check_exchange(t1, t2, t3, t4)


def test_formulas_symmetric_delay_are_exact():
    x = simulate(250 * MS, 5 * MS, 5 * MS, 10**18)
    assert x.offset_ns == pytest.approx(250 * MS)
    assert x.delay_ns == 10 * MS
    assert offset_ns(0, 15, 16, 11) == pytest.approx(10.0)
    assert delay_ns(0, 15, 16, 11) == 10


def test_asymmetric_delay_errs_by_half_the_asymmetry_within_the_bound():
    x = simulate(-250 * MS, 8 * MS, 2 * MS, 10**18)
    err = x.offset_ns - (-250 * MS)
    assert err == pytest.approx((8 - 2) / 2 * MS)
    assert abs(err) <= x.delay_ns / 2


def test_minimum_delay_filter_picks_the_least_queued_exchange():
    rng = np.random.default_rng(3)
    est = OffsetEstimator(window=16)
    t = 10**18
    for _ in range(16):  # symmetric base 5 ms, queueing of 0..20 ms on the way out only
        q = float(rng.uniform(0, 20 * MS))
        est.add(simulate(-250 * MS, 5 * MS + q, 5 * MS, t))
        t += 2_000 * MS
    est.add(simulate(-250 * MS, 5 * MS + 0.1 * MS, 5 * MS, t))  # one nearly clean exchange
    e = est.estimate()
    assert abs(e.offset_ns + 250 * MS) <= 0.06 * MS
    naive = np.mean([x.offset_ns for x in est._x])
    assert abs(naive + 250 * MS) > 2 * MS  # the mean would be far off: the filter matters


def test_jitter_gives_the_uncertainty_and_a_clean_link_is_within_the_bound():
    rng = np.random.default_rng(1)
    est = OffsetEstimator()
    t = 10**18
    for _ in range(16):
        est.add(simulate(3 * MS, 5 * MS + rng.uniform(0, 0.2 * MS), 5 * MS + rng.uniform(0, 0.2 * MS), t))
        t += 2_000 * MS
    e = est.estimate()
    assert abs(e.offset_ns - 3 * MS) < 0.2 * MS
    assert FLOOR_NS <= e.uncertainty_ns < 0.2 * MS
    assert e.ok(2 * MS)
    noisy = OffsetEstimator()
    for _ in range(16):  # offsets jittering by +-10 ms at the same delay: far over the 2 ms bound
        t += 2_000 * MS
        d = rng.uniform(-10 * MS, 10 * MS)
        noisy.add(simulate(3 * MS, 5 * MS + d, 5 * MS - d, t))
    assert noisy.estimate().uncertainty_ns > 2 * MS
    assert not noisy.estimate().ok(2 * MS)


def test_unknown_and_ageing():
    est = OffsetEstimator()
    assert not est.estimate().ok(2 * MS) and math.isinf(est.estimate().uncertainty_ns)
    t = 10**18
    for _ in range(4):
        est.add(simulate(0, MS, MS, t))
        t += 1_000 * MS
    fresh = est.estimate(t)
    later = est.estimate(t + 60_000 * MS)  # a minute without an exchange (the link is down)
    assert later.uncertainty_ns - fresh.uncertainty_ns == pytest.approx(60e9 * DRIFT_PPM * 1e-6, rel=0.05)
    assert not later.ok(2 * MS)


def test_a_step_in_offset_is_followed_after_a_few_exchanges():
    est = OffsetEstimator(window=16, step_after=3)
    t = 10**18
    for _ in range(10):
        est.add(simulate(0, 2 * MS, 2 * MS, t))
        t += 2_000 * MS
    for i in range(3):  # the server's clock steps 100 ms ahead
        est.add(simulate(100 * MS, 2 * MS, 2 * MS, t))
        t += 2_000 * MS
        if i < 2:
            assert abs(est.estimate().offset_ns) < 0.1 * MS  # one or two outliers do not move it
    assert est.steps == 1
    assert est.estimate().offset_ns == pytest.approx(100 * MS, abs=0.1 * MS)


def test_inconsistent_exchanges_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="before sent"):
        check_exchange(10, 11, 12, 9)
    with pytest.raises(ValueError, match="replied"):
        check_exchange(10, 12, 11, 20)
    with pytest.raises(ValueError, match="longer than the round trip"):
        check_exchange(10, 11, 30, 20)
    assert decode_reply(encode_reply(1, 2, 3)) == (1, 2, 3)
    assert decode_request(encode_request(-5)) == -5
    with pytest.raises(ValueError, match="8 bytes"):
        decode_request(b"xx")


def test_clock_test_offset_and_correction():
    assert clock_test_offset_ns({"SA_CLOCK_TEST_OFFSET_MS": "250"}) == 250 * MS
    assert clock_test_offset_ns({}) == 0
    with pytest.raises(ValueError, match="SA_CLOCK_TEST_OFFSET_MS"):
        clock_test_offset_ns({"SA_CLOCK_TEST_OFFSET_MS": "soon"})
    plain, ahead = Clock(0), Clock(0, skew_ns=250 * MS)
    assert abs(ahead.now_ns() - plain.now_ns() - 250 * MS) < 5 * MS
    ahead.set_correction(-250 * MS)
    assert abs(ahead.now_ns() - plain.now_ns()) < 5 * MS
    assert abs(ahead.raw_ns() - plain.now_ns() - 250 * MS) < 5 * MS  # the exchange reads the raw clock
