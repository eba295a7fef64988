"""Minimum-jerk joint trajectories that respect position, velocity and acceleration limits.

A move is one quintic per joint from the current state ``(p0, v0, a0)`` to the goal at rest
(``(pf, 0, 0)``): the minimum-jerk solution of Flash and Hogan for that duration. Re-planning from
the state the old plan has now keeps position, velocity and acceleration continuous. The duration
is the shortest (to a few per cent) for which every joint stays inside its range, velocity and
acceleration limits on the whole move; limits are checked exactly at the polynomial's extrema
(the real roots of its derivatives), not by sampling. All joints share the duration, so the gaze
moves along one smooth path and arrives at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

#: The shortest move considered (s), and the longest before giving up on a smooth one.
T_MIN_S = 0.05
T_MAX_S = 60.0
#: Peak velocity and acceleration of a rest-to-rest minimum-jerk move of distance D over T:
#: 1.875 D / T and (10 / sqrt(3)) D / T^2.
PEAK_V = 1.875
PEAK_A = 10.0 / np.sqrt(3.0)


@dataclass(frozen=True)
class JointBounds:
    """What one joint may do: range (rad), speed (rad/s), acceleration (rad/s^2)."""

    lo_rad: float
    hi_rad: float
    velocity_rad_s: float
    acceleration_rad_s2: float


def quintic_coef(p0: float, v0: float, a0: float, pf: float, T: float) -> list[float]:
    """The ascending coefficients (6 floats) of ``quintic``: plain floats, no Polynomial (a
    move's planning tries a dozen durations per joint, and a Polynomial costs ~20 us to make)."""
    D = pf - p0
    c3 = (20.0 * D - 12.0 * v0 * T - 3.0 * a0 * T**2) / (2.0 * T**3)
    c4 = (-30.0 * D + 16.0 * v0 * T + 3.0 * a0 * T**2) / (2.0 * T**4)
    c5 = (12.0 * D - 6.0 * v0 * T - a0 * T**2) / (2.0 * T**5)
    return [float(x) for x in (p0, v0, a0 / 2.0, c3, c4, c5)]


def quintic(p0: float, v0: float, a0: float, pf: float, T: float) -> Polynomial:
    """The minimum-jerk polynomial p(t), 0 <= t <= T, from (p0, v0, a0) to (pf, 0, 0)."""
    return Polynomial(quintic_coef(p0, v0, a0, pf, T))


def _deriv(c: list[float]) -> list[float]:
    """The ascending coefficients of the derivative (numpy's ``polyder``, in plain floats)."""
    return [c[i] * i for i in range(1, len(c))] or [0.0]


def _horner(c: list[float], t: float) -> float:
    """The polynomial with ascending coefficients ``c`` at ``t`` (numpy's ``polyval`` order)."""
    acc = 0.0
    for x in reversed(c):
        acc = acc * t + x
    return acc


def _range_on(c: list[float], ts, T: float) -> tuple[float, float]:
    """min and max of the polynomial with ascending coefficients ``c`` on [0, T], given the times
    ``ts`` inside where its derivative changes sign (other times in [0, T] may be among them:
    their values lie within the range anyway)."""
    lo = hi = _horner(c, 0.0)
    for t in (T, *ts):
        x = _horner(c, t)
        if x < lo:
            lo = x
        elif x > hi:
            hi = x
    return lo, hi


def _quadratic_roots(c: list[float], T: float) -> list[float]:
    """The real roots in (0, T), ascending, of ``c[0] + c[1] t + c[2] t^2``, in closed form."""
    k, b, a = c[0], c[1], c[2]
    if a == 0.0:
        return [] if b == 0.0 else [t for t in (-k / b,) if 0.0 < t < T]
    disc = b * b - 4.0 * a * k
    if disc < 0.0:
        return []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))  # without cancellation
    ts = sorted((q / a, k / q)) if q != 0.0 else [0.0]
    return [t for t in ts if 0.0 < t < T]


#: Newton steps at most for one root (a bracketed monotonic polynomial converges in a handful), and
#: the value, as a share of the bracket's larger end value, taken as zero
ROOT_STEPS = 60
ROOT_VALUE_TOL = 1e-12


def _sign_changes(c: list[float], marks: list[float], T: float) -> list[float]:
    """The times in (0, T) where the polynomial with ascending coefficients ``c`` changes sign,
    given the times ``marks`` (ascending, inside) where its derivative does. Between two marks the
    polynomial is monotonic, so a sign change there is one root: Newton's method kept inside its
    bracket (a false-position step where a Newton step would leave it: a root a rounding error
    from the bracket's end, as at a rest-to-rest move's ends, is found in a step or two). A root
    without a sign change (a tangency) is no extremum of the polynomial's integral, which is all
    these roots are for. Plain floats: numpy's companion-matrix roots cost ~40 us a cubic or
    quartic, and a move's planning checks dozens of quintics."""
    dc = _deriv(c)
    out = []
    a, fa = 0.0, _horner(c, 0.0)
    for b in (*marks, T):
        fb = _horner(c, b)
        if fa == 0.0 and a > 0.0:
            out.append(a)
        elif fa * fb < 0.0:
            out.append(_bracketed_root(c, dc, a, fa, b, fb))
        a, fa = b, fb
    return out


def _bracketed_root(c: list[float], dc: list[float], lo: float, f_lo: float, hi: float, f_hi: float) -> float:
    """The root of the monotonic polynomial ``c`` (derivative ``dc``) in [lo, hi], where its
    values ``f_lo`` and ``f_hi`` have opposite signs; or a time where its value is within
    ``ROOT_VALUE_TOL`` of the larger of those from zero (a near double root, as a rest-to-rest
    move's velocity at its end, where Newton only halves the distance a step): the integral's
    value there is off its extremum by that value times the distance, far below the limits' tolerances."""
    tiny = ROOT_VALUE_TOL * max(-f_lo if f_lo < 0.0 else f_lo, -f_hi if f_hi < 0.0 else f_hi)
    x = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    for _ in range(ROOT_STEPS):
        fx = _horner(c, x)
        if -tiny <= fx <= tiny:
            return x
        if (fx < 0.0) == (f_lo < 0.0):
            lo, f_lo = x, fx
        else:
            hi, f_hi = x, fx
        d = _horner(dc, x)
        x_new = x - fx / d if d != 0.0 else lo
        if not lo < x_new < hi:
            x_new = lo - f_lo * (hi - lo) / (f_hi - f_lo)
            if not lo < x_new < hi:
                x_new = 0.5 * (lo + hi)
        if abs(x_new - x) <= 1e-15 * (1.0 + abs(x)) or hi - lo <= 1e-15 * (1.0 + abs(hi)):
            return x_new
        x = x_new
    return x


def _extrema(c: list[float], T: float) -> tuple[list[float], list[float], list[float]]:
    """For the ascending coefficients ``c`` (six) of a quintic: the times in (0, T) where its
    acceleration, velocity and position have their extrema (the sign changes of jerk, acceleration
    and velocity), each level bracketed by the one below (the jerk, a quadratic, in closed form).
    The velocity's list also holds the acceleration's: a velocity root missed beside one of those is
    as good as it."""
    cv = _deriv(c)
    ca = _deriv(cv)
    t_jerk = _quadratic_roots(_deriv(ca), T)
    t_acc = _sign_changes(ca, t_jerk, T)
    marks = sorted(t_acc + t_jerk)
    return t_jerk, t_acc, _sign_changes(cv, marks, T) + marks


def feasible(p: Polynomial, T: float, b: JointBounds, tol: float = 1e-9) -> bool:
    """True when position, velocity and acceleration stay within ``b`` on [0, T]: checked at the
    ends and at the real critical points inside (cheapest check first)."""
    return feasible_coef([float(x) for x in p.coef], T, b, tol)


def feasible_coef(coef: list[float], T: float, b: JointBounds, tol: float = 1e-9) -> bool:
    """``feasible`` of the polynomial with ascending coefficients ``coef`` (at most 6)."""
    c = list(coef) + [0.0] * (6 - len(coef))
    cv = _deriv(c)
    ca = _deriv(cv)
    t_jerk = _quadratic_roots(_deriv(ca), T)
    lo, hi = _range_on(ca, t_jerk, T)
    if max(-lo, hi) > b.acceleration_rad_s2 * (1 + 1e-9):
        return False
    t_acc = _sign_changes(ca, t_jerk, T)
    lo, hi = _range_on(cv, t_acc, T)
    if max(-lo, hi) > b.velocity_rad_s * (1 + 1e-9):
        return False
    marks = sorted(t_acc + t_jerk)
    lo, hi = _range_on(c, _sign_changes(cv, marks, T) + marks, T)
    return lo >= b.lo_rad - tol and hi <= b.hi_rad + tol


def rest_to_rest_duration(distance: float, b: JointBounds) -> float:
    """The shortest minimum-jerk rest-to-rest duration for ``distance`` under the limits."""
    D = abs(distance)
    return max(T_MIN_S, PEAK_V * D / b.velocity_rad_s, float(np.sqrt(PEAK_A * D / b.acceleration_rad_s2)))


@dataclass
class Segment:
    """One piece of a plan: a polynomial per joint on [t0_s, t0_s + duration_s]."""

    t0_s: float
    duration_s: float
    polys: list[Polynomial]

    def __post_init__(self) -> None:
        # plain float coefficients (highest first) for Horner's rule: the 100 Hz control tick
        # evaluates six polynomials, and numpy's Polynomial costs ~20 us a call
        self._coef = []
        for q in self.polys:
            c = [float(x) for x in q.coef]
            d1 = _deriv(c)
            self._coef.append([tuple(reversed(d)) for d in (c, d1, _deriv(d1))])

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        out = np.empty((3, len(self.polys)))
        for j, derivs in enumerate(self._coef):
            for k, coef in enumerate(derivs):
                acc = 0.0
                for c in coef:
                    acc = acc * tau + c
                out[k, j] = acc
        return out[0], out[1], out[2]


@dataclass
class Plan:
    """A multi-joint move from ``t0_s``: one or two segments (stop first, then go), then rest at
    ``goal_rad``."""

    segments: list[Segment]
    goal_rad: np.ndarray

    @property
    def t0_s(self) -> float:
        return self.segments[0].t0_s if self.segments else 0.0

    @property
    def duration_s(self) -> float:
        return sum(s.duration_s for s in self.segments)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) per joint at time ``t_s``."""
        for seg in self.segments:
            if t_s < seg.t0_s + seg.duration_s:
                return seg.state(t_s)
        n = len(self.goal_rad)
        return self.goal_rad.copy(), np.zeros(n), np.zeros(n)

    def done(self, t_s: float) -> bool:
        return t_s >= self.t0_s + self.duration_s


def hold_plan(t_s: float, p: np.ndarray) -> Plan:
    """Stay at ``p``."""
    return Plan([], np.asarray(p, dtype=float).copy())


def _all_feasible(p0, v0, a0, goal, T, bounds) -> list[Polynomial] | None:
    coefs = [quintic_coef(p0[j], v0[j], a0[j], goal[j], T) for j in range(len(goal))]
    if all(feasible_coef(c, T, b) for c, b in zip(coefs, bounds, strict=True)):
        return [Polynomial(c) for c in coefs]
    return None


def _direct(t_s, p0, v0, a0, goal, bounds, T_lo: float, T_hi: float) -> Plan | None:
    """The shortest one-quintic move with a duration in [T_lo, T_hi], or None."""
    T_bad, T = None, T_lo
    polys = _all_feasible(p0, v0, a0, goal, T, bounds)
    while polys is None and T < T_hi:
        T_bad, T = T, min(T * 1.25, T_hi)
        polys = _all_feasible(p0, v0, a0, goal, T, bounds)
    if polys is None:
        return None
    if T_bad is not None:  # tighten the bracket (feasibility is near-monotonic here)
        for _ in range(5):
            mid = 0.5 * (T_bad + T)
            q = _all_feasible(p0, v0, a0, goal, mid, bounds)
            if q is None:
                T_bad = mid
            else:
                T, polys = mid, q
    return Plan([Segment(t_s, T, polys)], goal)


def _stop_then_go(t_s, p0, v0, goal, bounds) -> Plan | None:
    """Brake smoothly (velocity v0 (1 - 3 u^2 + 2 u^3), peak deceleration 1.5 v0 / T), then a
    rest-to-rest move to the goal. None when the braking would leave the range."""
    T_stop = max(max(1.5 * abs(v) / b.acceleration_rad_s2 for v, b in zip(v0, bounds, strict=True)), T_MIN_S)
    p_stop = p0 + v0 * T_stop / 2.0
    if any(not b.lo_rad - 1e-12 <= x <= b.hi_rad + 1e-12 for x, b in zip(p_stop, bounds, strict=True)):
        return None
    stop = Segment(t_s, T_stop, [quintic(p, v, 0.0, x, T_stop) for p, v, x in zip(p0, v0, p_stop, strict=True)])
    T_go = max(rest_to_rest_duration(g - p, b) for g, p, b in zip(goal, p_stop, bounds, strict=True))
    if np.all(np.abs(goal - p_stop) < 1e-12):
        return Plan([stop], p_stop)
    go = Segment(t_s + T_stop, T_go, [quintic(p, 0.0, 0.0, g, T_go) for p, g in zip(p_stop, goal, strict=True)])
    return Plan([stop, go], goal)


#: where ``_brake_in_range`` tries to stop: these shares of the way from the position to the range's
#: edge ahead of each joint's velocity
BRAKE_SHARES = (0.25, 0.5, 0.75, 0.9, 0.97, 1.0)


def _brake_in_range(t_s, p0, v0, a0, goal, bounds) -> Plan | None:
    """Brake with one quintic from the state as it is (a neck already decelerating keeps doing so)
    to rest short of the range's edge ahead, then a rest-to-rest move to the goal: the state a
    move near the edge leaves when a new goal lies behind, where the smooth stop of
    ``_stop_then_go`` (which drops the deceleration) would overrun the edge. None when no stop fits."""
    edge = np.array([b.hi_rad if v > 0 else b.lo_rad for v, b in zip(v0, bounds, strict=True)])
    for share in BRAKE_SHARES:
        p_stop = p0 + share * (edge - p0)
        brake = _direct(t_s, p0, v0, a0, p_stop, bounds, T_MIN_S, T_MAX_S)
        if brake is None:
            continue
        stop = brake.segments[0]
        if np.all(np.abs(goal - p_stop) < 1e-12):
            return Plan([stop], p_stop)
        T_go = max(rest_to_rest_duration(g - p, b) for g, p, b in zip(goal, p_stop, bounds, strict=True))
        go_t0 = t_s + stop.duration_s
        go = Segment(go_t0, T_go, [quintic(p, 0.0, 0.0, g, T_go) for p, g in zip(p_stop, goal, strict=True)])
        return Plan([stop, go], goal)
    return None


def _violation(coef: list[float], T: float, b: JointBounds) -> float:
    """How far the polynomial with ascending coefficients ``coef`` leaves ``b`` on [0, T], as the
    largest of its acceleration and velocity excess (shares of the limit) and its position excess
    (share of the range); <= 0 inside. For the quintics to ``(pf, 0, 0)`` over a fixed T this is
    convex in pf (each term is the largest, over t, of an affine function of pf)."""
    cv = _deriv(coef)
    ca = _deriv(cv)
    t_jerk, t_acc, t_vel = _extrema(coef, T)
    lo_a, hi_a = _range_on(ca, t_jerk, T)
    lo_v, hi_v = _range_on(cv, t_acc, T)
    lo_p, hi_p = _range_on(coef, t_vel, T)
    span = b.hi_rad - b.lo_rad
    return max(
        max(-lo_a, hi_a) / b.acceleration_rad_s2 - 1.0,
        max(-lo_v, hi_v) / b.velocity_rad_s - 1.0,
        (b.lo_rad - lo_p) / span,
        (hi_p - b.hi_rad) / span,
    )


#: golden-section steps of ``_stop_point`` (the bracket shrinks to 0.618^n of the range); the growth
#: of the braking duration between tries in ``_stop_anywhere`` and the bisections that then tighten it
STOP_POINT_STEPS = 48
STOP_T_GROWTH = 1.25
STOP_T_BISECTIONS = 4


def _stop_point(p0: float, v0: float, a0: float, T: float, b: JointBounds) -> float | None:
    """A rest position in the range that one quintic from ``(p0, v0, a0)`` reaches over exactly
    ``T`` within the limits, or None. The feasible positions form an interval (``_violation`` is
    convex in it): a golden-section search for its least violation, stopping at the first feasible."""
    f = lambda x: _violation(quintic_coef(p0, v0, a0, x, T), T, b)  # noqa: E731
    lo, hi = b.lo_rad, b.hi_rad
    r = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - r * (hi - lo), lo + r * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(STOP_POINT_STEPS):
        for x, fx in ((x1, f1), (x2, f2)):
            if fx <= 0.0 and feasible_coef(quintic_coef(p0, v0, a0, x, T), T, b):
                return x
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - r * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + r * (hi - lo)
            f2 = f(x2)
    return None


def _stop_points(p0, v0, a0, T: float, bounds) -> np.ndarray | None:
    """``_stop_point`` of every joint over the shared duration ``T``, or None when one has none."""
    stops = []
    for p, v, a, b in zip(p0, v0, a0, bounds, strict=True):
        x = _stop_point(float(p), float(v), float(a), T, b)
        if x is None:
            return None
        stops.append(x)
    return np.array(stops)


def _stop_anywhere(t_s, p0, v0, a0, goal, bounds) -> Plan | None:
    """Brake with one quintic from the state as it is to rest at a position of each joint's own
    (searched, not a common share of the way to the edge), over the shortest shared duration that
    lets every joint stop within the limits (to a few per cent), then a rest-to-rest move to the
    goal. The last resort of ``plan_move``: a state on a feasible plan always has such a stop (that
    plan's own rest), but a joint far from its edge and one near it may need stops that no common
    share gives."""
    # no stop is shorter than the time to lose the velocity at full deceleration
    T_bad, T = None, max(T_MIN_S, max(abs(float(v)) / b.acceleration_rad_s2 for v, b in zip(v0, bounds, strict=True)))
    p_stop = _stop_points(p0, v0, a0, T, bounds)
    while p_stop is None and T < T_MAX_S:
        T_bad, T = T, min(T * STOP_T_GROWTH, T_MAX_S)
        p_stop = _stop_points(p0, v0, a0, T, bounds)
    if p_stop is None:
        return None
    if T_bad is not None:  # tighten the bracket, keeping the shortest duration found feasible
        for _ in range(STOP_T_BISECTIONS):
            mid = 0.5 * (T_bad + T)
            q = _stop_points(p0, v0, a0, mid, bounds)
            if q is None:
                T_bad = mid
            else:
                T, p_stop = mid, q
    stop = Segment(t_s, T, [quintic(p, v, a, x, T) for p, v, a, x in zip(p0, v0, a0, p_stop, strict=True)])
    if np.all(np.abs(goal - p_stop) < 1e-12):
        return Plan([stop], p_stop)
    T_go = max(rest_to_rest_duration(g - p, b) for g, p, b in zip(goal, p_stop, bounds, strict=True))
    go = Segment(t_s + T, T_go, [quintic(p, 0.0, 0.0, g, T_go) for p, g in zip(p_stop, goal, strict=True)])
    return Plan([stop, go], goal)


def plan_move(
    t_s: float, p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, goal: np.ndarray, bounds: list[JointBounds]
) -> Plan:
    """The shortest feasible minimum-jerk move from the state ``(p0, v0, a0)`` to ``goal``.

    Candidates: one quintic from the state as it is; one from the state without its
    acceleration (a step in acceleration, still within the limits); a smooth stop followed by a
    rest-to-rest move (for reversals at speed, where one quintic would overshoot the range); last,
    a braking quintic that keeps the deceleration, then a rest-to-rest move (``_brake_in_range``). The
    goal is clamped into each joint's range first. ValueError when none fits (the state cannot
    stop inside the range at all).
    """
    goal = np.array([np.clip(g, b.lo_rad, b.hi_rad) for g, b in zip(goal, bounds, strict=True)])
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in (p0, v0, a0))
    if np.all(np.abs(goal - p0) < 1e-12) and np.all(np.abs(v0) < 1e-12) and np.all(np.abs(a0) < 1e-12):
        return hold_plan(t_s, goal)
    T0 = max(rest_to_rest_duration(g - p, b) for g, p, b in zip(goal, p0, bounds, strict=True))
    fallback = _stop_then_go(t_s, p0, v0, goal, bounds)
    T_hi = T_MAX_S if fallback is None else max(fallback.duration_s, T0)
    for a_start in (a0, np.zeros_like(a0)):
        plan = _direct(t_s, p0, v0, a_start, goal, bounds, T0, T_hi)
        if plan is not None:
            return plan
    if fallback is not None:
        return fallback
    braked = _brake_in_range(t_s, p0, v0, a0, goal, bounds)
    if braked is not None:
        return braked
    anywhere = _stop_anywhere(t_s, p0, v0, a0, goal, bounds)
    if anywhere is not None:
        return anywhere
    raise ValueError(f"no feasible move from {p0.tolist()} (v {v0.tolist()}) to {goal.tolist()}")
