"""Minimum-jerk planning under limits, re-planning from a moving state, and the limit guard."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from shared_attention.modules.head_ctrl.limiter import LimitGuard, _stoppable, braking_distance
from shared_attention.modules.head_ctrl.trajectory import (
    JointBounds,
    feasible,
    plan_move,
    quintic,
    rest_to_rest_duration,
)

B = [JointBounds(np.radians(-45), np.radians(45), 2.0, 8.0), JointBounds(np.radians(-30), np.radians(45), 2.0, 8.0)]


def sampled(plan, n: int = 1001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ts = plan.t0_s + np.linspace(0.0, plan.duration_s, n)
    states = [plan.state(t) for t in ts]
    return tuple(np.array([s[k] for s in states]) for k in range(3))


def within(plan, bounds=B, slack: float = 1e-7) -> None:
    p, v, a = sampled(plan)
    for j, b in enumerate(bounds):
        assert p[:, j].min() >= b.lo_rad - slack and p[:, j].max() <= b.hi_rad + slack
        assert np.abs(v[:, j]).max() <= b.velocity_rad_s * (1 + 1e-6)
        assert np.abs(a[:, j]).max() <= b.acceleration_rad_s2 * (1 + 1e-6)


def test_quintic_meets_its_boundary_conditions() -> None:
    q = quintic(0.1, 0.7, -2.0, 0.5, 0.8)
    assert q(0.0) == pytest.approx(0.1) and q.deriv()(0.0) == pytest.approx(0.7)
    assert q.deriv(2)(0.0) == pytest.approx(-2.0)
    assert q(0.8) == pytest.approx(0.5) and q.deriv()(0.8) == pytest.approx(0.0, abs=1e-9)
    assert q.deriv(2)(0.8) == pytest.approx(0.0, abs=1e-9)


def test_rest_to_rest_is_as_short_as_the_limits_allow() -> None:
    p0, goal = np.array([0.0, 0.0]), np.radians([30.0, 10.0])
    plan = plan_move(0.0, p0, np.zeros(2), np.zeros(2), goal, B)
    assert plan.duration_s == pytest.approx(rest_to_rest_duration(goal[0], B[0]))
    within(plan)
    _, v, a = sampled(plan)
    # one limit is reached (acceleration here: 30 deg is a short move for 2 rad/s)
    assert np.abs(a[:, 0]).max() == pytest.approx(8.0, rel=1e-3)
    # both joints arrive together
    assert np.allclose(plan.state(plan.duration_s)[0], goal)


def test_feasible_catches_a_too_fast_move() -> None:
    q = quintic(0.0, 0.0, 0.0, 0.5, 0.2)
    assert not feasible(q, 0.2, B[0])
    assert feasible(quintic(0.0, 0.0, 0.0, 0.5, 1.0), 1.0, B[0])


angles = st.floats(np.radians(-29), np.radians(44))


@settings(max_examples=40, deadline=None)
@given(
    start=st.tuples(angles, angles),
    g1=st.tuples(angles, angles),
    g2=st.tuples(angles, angles),
    frac=st.floats(0.05, 0.95),
)
# the tilt racing to within 1 deg of its lower edge while the pan drifts slowly, re-planned back to 0:
# no common share of the way to the edges stops both joints in one shared duration
@example(start=(0.5, 0.125), g1=(0.375, -0.505859375), g2=(0.0, 0.0), frac=0.640625)
def test_replanning_mid_move_is_continuous_and_within_limits(start, g1, g2, frac) -> None:
    first = plan_move(0.0, np.array(start), np.zeros(2), np.zeros(2), np.array(g1), B)
    t = frac * first.duration_s
    p, v, a = first.state(t)
    second = plan_move(t, p, v, a, np.array(g2), B)
    p2, v2, a2 = second.state(t)
    assert np.allclose(p2, p, atol=1e-12) and np.allclose(v2, v, atol=1e-9)
    within(second)
    assert np.allclose(second.state(t + second.duration_s)[0], np.array(g2))


def test_goal_outside_the_range_is_clamped_into_it() -> None:
    plan = plan_move(0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.radians([90.0, -60.0]), B)
    assert np.allclose(plan.goal_rad, [B[0].hi_rad, B[1].lo_rad])
    within(plan)


@settings(max_examples=30, deadline=None)
@given(wanted=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=50, max_size=50))
def test_guard_keeps_any_request_sequence_within_the_limits(wanted) -> None:
    g = LimitGuard(B)
    g.reset(np.zeros(2))
    dt, ps = 0.01, [np.zeros(2)]
    for w in wanted:
        p, _, _ = g.step(np.array(w), dt)
        ps.append(p)
    ps = np.array(ps)
    v = np.diff(ps, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.abs(v).max() <= 2.0 + 1e-9 and np.abs(a).max() <= 8.0 + 1e-6
    for j, b in enumerate(B):
        assert ps[:, j].min() >= b.lo_rad and ps[:, j].max() <= b.hi_rad


def test_guard_passes_a_feasible_plan_unchanged() -> None:
    plan = plan_move(0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.radians([40.0, -25.0]), B)
    g = LimitGuard(B)
    g.reset(np.zeros(2))
    for k in range(1, 120):
        p_want = plan.state(k * 0.01)[0]
        p, _, limited = g.step(p_want, 0.01)
        assert not limited and np.allclose(p, p_want, atol=1e-12)


def test_guard_brakes_before_the_range_end() -> None:
    g = LimitGuard(B)
    g.reset(np.array([0.0, 0.0]), np.array([2.0, 0.0]))  # racing towards +45 deg at full speed
    ps = []
    for _ in range(100):
        p, _, _ = g.step(np.array([10.0, 0.0]), 0.01)  # and asked to go far beyond
        ps.append(p[0])
    v = np.diff(np.array([0.0] + ps)) / 0.01
    assert max(ps) <= B[0].hi_rad + 1e-12
    assert np.abs(np.diff(v)).max() / 0.01 <= 8.0 + 1e-6


def _stoppable_by_bisection(room: float, a: float, dt: float) -> float:
    """The definition, searched: the largest v whose braking distance stays within ``room``."""
    if room <= 0.0:
        return 0.0
    lo, hi = 0.0, max(room / dt, 1e-9)
    if braking_distance(hi, a, dt) <= room:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if braking_distance(mid, a, dt) <= room else (lo, mid)
    return lo


def test_the_closed_form_stoppable_speed_is_the_searched_one_and_never_over_the_room() -> None:
    rng = np.random.default_rng(0)
    rooms = np.concatenate([rng.uniform(0, 2.0, 3000), rng.uniform(0, 1e-3, 1000)])
    c_dt = 8.0 * 0.01 * 0.01  # the kinks: one tick's braking a dt, times dt
    kinks = np.array([c_dt * n * (n + 1) / 2.0 for n in range(200)])  # exactly at a kink, and around it
    for room in [*rooms, *kinks, *(kinks * (1 + 1e-12)), *(kinks * (1 - 1e-12))]:
        for a, dt in ((8.0, 0.01), (3.0, 0.013)):
            v = _stoppable(float(room), a, dt)
            assert braking_distance(v, a, dt) <= room
            assert abs(v - _stoppable_by_bisection(float(room), a, dt)) <= 1e-9 * max(1.0, v)


def test_a_move_braking_near_the_edge_stops_inside_the_range_and_turns_back() -> None:
    # a move towards 0.766 rad, 0.045 rad short of the tilt's edge, re-planned 62.5 % of the way
    # to go back to 0: the smooth stop would overrun the edge; braking as the neck already does fits
    first = plan_move(0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.array([0.0, 0.765625]), B)
    t = 0.625 * first.duration_s
    p, v, a = first.state(t)
    second = plan_move(t, p, v, a, np.zeros(2), B)
    assert len(second.segments) == 2
    within(second)
    assert np.allclose(second.state(t + second.duration_s)[0], np.zeros(2))


def _joint_goal(b: JointBounds):
    """A goal anywhere in the joint's range, often on its edge (where the controller clamps one)."""
    return st.one_of(st.sampled_from([b.lo_rad, b.hi_rad]), st.floats(b.lo_rad, b.hi_rad))


goals = st.tuples(_joint_goal(B[0]), _joint_goal(B[1]))


@settings(max_examples=40, deadline=None)
@given(start=goals, hops=st.lists(st.tuples(goals, st.floats(0.0, 1.0)), min_size=2, max_size=4))
def test_replanning_again_and_again_from_any_reached_state_finds_a_move_within_limits(start, hops) -> None:
    plan = plan_move(0.0, np.array(start), np.zeros(2), np.zeros(2), np.array(hops[0][0]), B)
    for goal, frac in hops[1:]:
        t = plan.t0_s + frac * plan.duration_s
        p, v, a = plan.state(t)
        plan = plan_move(t, p, v, a, np.array(goal), B)
        p2, v2, _ = plan.state(t)
        assert np.allclose(p2, p, atol=1e-12) and np.allclose(v2, v, atol=1e-9)
        within(plan)
