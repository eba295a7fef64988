"""The head controller codel: a target point in, one joint command per tick out. No I/O.

Per tick: take the latest measured joints (to start from, and to re-synchronise when the robot is
far from what was commanded), re-plan a minimum-jerk move when the goal changed, evaluate the
plan at the tick's time, pass it through the limit guard, and return the command. A new target
is checked (``look_at.check_target``) and solved (``look_at.solve_look_at``) once; a rejected one
raises ``TargetRejected`` and changes nothing, so the head keeps doing what it did (holds still
when it was still). ``at_rest`` says when a tick has nothing left to do (the plan has ended:
every tick would send the same command, which the neck keeps following): the component then
ticks only to hold, until an input changes something.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.head_ctrl.limiter import LimitGuard
from shared_attention.modules.head_ctrl.look_at import (
    AimRay,
    LookAtSolution,
    TargetRejected,
    check_target,
    make_aim,
    solve_look_at,
)
from shared_attention.modules.head_ctrl.trajectory import JointBounds, Plan, hold_plan, plan_move
from shared_attention.scene.robot import NeckLimits, RobotModel


@dataclass(frozen=True)
class Command:
    """What to send at ``t_s``: positions (rad) and feed-forward velocities (rad/s) of pan, tilt."""

    t_s: float
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    limited: bool


def _finite_pair(values) -> tuple[float, float] | tuple[None, None]:
    """Two finite floats from a pair (a list, a tuple, an array), else (None, None)."""
    try:
        a, b = values
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return None, None
    return (a, b) if math.isfinite(a) and math.isfinite(b) else (None, None)


def bounds_of(limits: NeckLimits) -> list[JointBounds]:
    """Per-joint bounds (pan, tilt) of a ``NeckLimits``."""
    return [
        JointBounds(*limits.pan_rad, limits.velocity_rad_s, limits.acceleration_rad_s2),
        JointBounds(*limits.tilt_rad, limits.velocity_rad_s, limits.acceleration_rad_s2),
    ]


def check_limits(hardware: NeckLimits, wanted: NeckLimits, position_rad: np.ndarray | None) -> None:
    """Refuse limits that exceed the hardware's or that leave the head outside its range."""
    for name, hw, w in (
        ("pan_rad", hardware.pan_rad, wanted.pan_rad),
        ("tilt_rad", hardware.tilt_rad, wanted.tilt_rad),
    ):
        if not (np.all(np.isfinite(w)) and hw[0] - 1e-12 <= w[0] < w[1] <= hw[1] + 1e-12):
            raise ValueError(
                f"{name} must be an increasing pair within the hardware's [{hw[0]:.4f}, {hw[1]:.4f}] rad, got {list(w)}"
            )
    for name, hw, w in (
        ("velocity_rad_s", hardware.velocity_rad_s, wanted.velocity_rad_s),
        ("acceleration_rad_s2", hardware.acceleration_rad_s2, wanted.acceleration_rad_s2),
    ):
        if not (np.isfinite(w) and 0.0 < w <= hw + 1e-12):
            raise ValueError(f"{name} must be in (0, {hw:g}] (the hardware's), got {w}")
    if position_rad is not None and not wanted.contains(*position_rad, tol=1e-6):
        raise ValueError(
            f"the head is at {np.degrees(position_rad).round(2).tolist()} deg, outside the new "
            "range: move it inside first"
        )


class HeadController:
    """Plans and limits neck motion towards the gaze that centres a target in ``view``."""

    def __init__(
        self,
        robot: RobotModel,
        view: str = "view",
        limits: NeckLimits | None = None,
        period_s: float = 0.01,
        replan_tol_rad: float = 1e-4,
        resync_rad: float = 0.2,
    ) -> None:
        self.robot = robot
        self.aim = make_aim(robot, view)
        self.aim_ray = AimRay(robot, self.aim)
        self.limits = limits or robot.limits
        check_limits(robot.limits, self.limits, None)
        self.period_s = period_s
        self.replan_tol_rad = replan_tol_rad
        self.resync_rad = resync_rad
        self.guard = LimitGuard(bounds_of(self.limits))
        self.plan: Plan | None = None
        self.goal_rad: np.ndarray | None = None
        self.target: np.ndarray | None = None
        self.solution: LookAtSolution | None = None
        self.measured_rad: np.ndarray | None = None
        self.measured_vel: np.ndarray | None = None
        self.t_last: float | None = None
        self.resyncs = 0
        self._replan = False

    # --- inputs ------------------------------------------------------------------------------

    def measure(self, position_rad, velocity_rad_s=None) -> None:
        """The robot's measured pan and tilt (rad) and their velocities (rad/s)."""
        pan, tilt = _finite_pair(position_rad)
        if pan is None:
            raise ValueError(f"measured joints must be 2 finite angles, got {position_rad!r}")
        v = (0.0, 0.0) if velocity_rad_s is None else _finite_pair(velocity_rad_s)
        self.measured_rad = np.array((pan, tilt))
        self.measured_vel = np.zeros(2) if v[0] is None else np.array(v)

    def posture(self) -> np.ndarray | None:
        """The best knowledge of where the head is: the last command, else the measurement."""
        return (
            self.guard.p.copy()
            if self.guard.p is not None
            else (None if self.measured_rad is None else self.measured_rad.copy())
        )

    def set_target(self, p_world) -> LookAtSolution:
        """Look at a world point (m). Raises ``TargetRejected`` (and changes nothing) when bad."""
        posture = self.posture()
        pan, tilt = (0.0, 0.0) if posture is None else (float(posture[0]), float(posture[1]))
        p = check_target(self.robot, self.aim, p_world, pan, tilt)
        if self.target is not None and self.solution is not None and np.linalg.norm(p - self.target) < 1e-6:
            return self.solution
        sol = solve_look_at(self.robot, self.aim, p, self.limits)
        if not (np.isfinite(sol.pan_rad) and np.isfinite(sol.tilt_rad)):
            raise TargetRejected(f"no joint angles for target {p.tolist()}")
        self.target, self.solution = p, sol
        self._set_goal(np.array([sol.pan_rad, sol.tilt_rad]))
        return sol

    def set_joint_goal(self, goal_rad) -> None:
        """Move to joint angles (rad), clamped into the limits; forgets any target point."""
        g = np.asarray(goal_rad, dtype=float)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise TargetRejected(f"joint goal must be 2 finite angles, got {goal_rad!r}")
        self.target, self.solution = None, None
        self._set_goal(np.array(self.limits.clamp(*g)))

    def hold(self) -> None:
        """Stop smoothly where the head is going now (the braking point), then stay."""
        if self.plan is None or self.t_last is None:
            self.target, self.solution, self.goal_rad = None, None, None
            return
        p, v, _ = self.plan.state(self.t_last)
        stop = p + v * np.abs(v) / (2.0 * self.limits.acceleration_rad_s2)
        self.set_joint_goal(stop)

    def set_limits(self, limits: NeckLimits) -> None:
        """Narrower joint ranges or slower motion than the hardware's; re-plans."""
        check_limits(self.robot.limits, limits, self.posture())
        self.limits = limits
        self.guard.bounds = bounds_of(limits)
        if self.target is not None:
            self.solution = solve_look_at(self.robot, self.aim, self.target, limits)
            self.goal_rad = np.array([self.solution.pan_rad, self.solution.tilt_rad])
        elif self.goal_rad is not None:
            self.goal_rad = np.array(limits.clamp(*self.goal_rad))
        self._replan = True

    def _set_goal(self, goal: np.ndarray) -> None:
        if self.goal_rad is None or np.max(np.abs(goal - self.goal_rad)) > self.replan_tol_rad:
            self.goal_rad = goal
            self._replan = True

    # --- the tick ----------------------------------------------------------------------------

    def tick(self, t_s: float, lead_s: float = 0.0) -> Command | None:
        """The command for time ``t_s`` (s, monotonic), or None before any measurement: the plan
        at ``t_s + lead_s`` (a set-point held longer than a control period leads the plan)."""
        if self.plan is None:
            if self.measured_rad is None:
                return None
            self.guard.reset(self.measured_rad, self.measured_vel)
            self.plan = hold_plan(t_s, self.guard.p)
            self._replan = self.goal_rad is not None
        elif self.measured_rad is not None and self.off_command(self.measured_rad):
            # the robot is not where it was told to be (moved by hand, blocked): start from it
            self.resyncs += 1
            self.guard.reset(self.measured_rad, self.measured_vel)
            self.plan = hold_plan(t_s, self.guard.p)
            self._replan = True
            self.t_last = None
        if self._replan:
            if self.goal_rad is None:
                self.goal_rad = self.guard.p.copy()
            p0, v0, a0 = self.plan.state(t_s)
            if self._limited_last:
                p0, v0, a0 = self.guard.p.copy(), self.guard.v.copy(), np.zeros(2)
            try:
                self.plan = plan_move(t_s, p0, v0, a0, self.goal_rad, bounds_of(self.limits))
                self._replan = False
            except ValueError:  # cannot stop inside the range from here: the guard brakes first
                self.plan = hold_plan(t_s, self.guard.p)
        p_want, v_ff, _ = self.plan.state(t_s + lead_s)
        dt = self.period_s if self.t_last is None else t_s - self.t_last
        self.t_last = t_s
        p, v_fd, limited = self.guard.step(p_want, dt)
        self._limited_last = limited
        if limited:
            self._replan = True
        return Command(t_s, p, v_fd if limited else v_ff, limited)

    _limited_last = False

    # --- whether there is work ----------------------------------------------------------------

    def off_command(self, position_rad) -> bool:
        """Whether a measurement changes what the next tick sends: nothing commanded yet, or the
        neck further than ``resync_rad`` from the last command (moved by hand, blocked), where the
        tick starts again from it. Nearer, the tick's command does not depend on the measurement."""
        sent = self.guard.p
        if sent is None or position_rad is None:
            return True
        (pan, tilt), (pan_sent, tilt_sent) = position_rad, sent.tolist()
        return abs(pan - pan_sent) > self.resync_rad or abs(tilt - tilt_sent) > self.resync_rad

    def pending(self) -> bool:
        """A re-plan waits or the guard limited the last command: the next tick is due in a period."""
        return self._replan or self._limited_last

    def at_rest(self, t_s: float) -> bool:
        """Nothing to do at ``t_s`` until an input: the plan has ended, no re-plan is pending and
        the guard did not limit the last command, so every tick would send that command again.
        The neck may still creep onto it (the plant follows the last command it got): that needs
        no tick, and a neck pushed away by more than ``resync_rad`` is seen by the next hold tick."""
        return not (self.plan is None or self._replan or self._limited_last or not self.plan.done(t_s))

    # --- what the component reports ----------------------------------------------------------

    def gaze_error_rad(self) -> float | None:
        """Angle between the measured gaze and the target (rad), or None without both."""
        if self.target is None or self.measured_rad is None:
            return None
        pan, tilt = self.measured_rad.tolist()
        return self.aim_ray.gaze_error_rad(pan, tilt, self.target.tolist())

    def joint_error_rad(self) -> float | None:
        """Largest difference between the measured joints and the goal (rad)."""
        if self.goal_rad is None or self.measured_rad is None:
            return None
        return float(np.max(np.abs(self.measured_rad - self.goal_rad)))

    def settled(self, tolerance_rad: float) -> bool:
        """Arrived: the gaze (or, for a clamped target, the joints) within ``tolerance_rad``."""
        if self.goal_rad is None or self.measured_rad is None:
            return False
        if self.solution is not None and not self.solution.clamped:
            err = self.gaze_error_rad()
            return err is not None and err < tolerance_rad
        je = self.joint_error_rad()
        return je is not None and je < tolerance_rad
