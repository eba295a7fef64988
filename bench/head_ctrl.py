"""head_ctrl benchmark: settling time of 30 deg gaze shifts, and the control task's real timing.

1. Settling (simulated time, 100 Hz): the controller against the simulator's neck plant
   (``sim.neck.NeckPlant``, same limits). For each 30 deg gaze shift (pan, tilt, diagonal), the
   plan's duration and the time until the target stays within 2 px and within 0.1 deg of the
   image centre.
2. Timing (real time): the controller ticked by the runtime's periodic task (runtime.tasks.Task,
   10 ms), the target jumping every 0.4 s (so that re-planning is included): mean period,
   jitter (std and p99 of |period - 10 ms|), overruns (the runtime's count: a cycle that ended
   after the next one was due) and the tick's own cost.

    shared-attention bench head_ctrl [--scenario face_to_face] [--duration 5] [--view view]
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
from shared_attention.bench.timing import Goal, goal_cells, goal_fields, percentile
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.modules.head_ctrl.look_at import aim_world, gaze_error_rad
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.tasks import Task
from shared_attention.scene.scenario import load_knowledge
from shared_attention.sim.neck import NeckPlant

DT = 0.01
#: The design's budget: the control task at 100 Hz or more (mean period <= 10 ms, 1 % slack).
GOAL_PERIOD_MS = Goal(10.1, unit=" ms")


def settle(
    ctrl: HeadController, plant: NeckPlant, p_target: np.ndarray, px_rad: float, max_s: float = 5.0
) -> tuple[float, float, float]:
    """(plan duration, time to stay within 2 px, time to stay within 0.1 deg) after a new target."""
    ctrl.set_target(p_target)
    t_px = t_deg = None
    t, t0 = ctrl.t_last + DT if ctrl.t_last is not None else 0.0, None
    errs = []
    for _ in range(int(max_s / DT)):
        ctrl.measure(plant.q, plant.v)
        cmd = ctrl.tick(t)
        if t0 is None:
            t0 = t
        plant.command(["pan", "tilt"], list(cmd.position_rad), list(cmd.velocity_rad_s))
        plant.step(DT)
        err = gaze_error_rad(ctrl.robot, ctrl.aim, float(plant.q[0]), float(plant.q[1]), p_target)
        errs.append((t + DT - t0, err))
        t += DT
    ctrl.measure(plant.q, plant.v)

    def last_out(thr: float) -> float:
        out = [s for s, e in errs if e >= thr]
        return out[-1] + DT if out else 0.0

    t_px, t_deg = last_out(px_rad), last_out(np.radians(0.1))
    return ctrl.plan.duration_s, t_px, t_deg


def point_on_gaze(ctrl: HeadController, pan: float, tilt: float, dist: float = 1.0) -> np.ndarray:
    o, d = aim_world(ctrl.robot, ctrl.aim, pan, tilt)
    return o + dist * d


def gaze_shift_deg(ctrl: HeadController, a_deg, b_deg) -> float:
    """The angle between the gaze rays at two postures (deg)."""
    _, da = aim_world(ctrl.robot, ctrl.aim, *np.radians(a_deg))
    _, db = aim_world(ctrl.robot, ctrl.aim, *np.radians(b_deg))
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(da, db)), da @ db)))


def exact_shift(ctrl: HeadController, a_deg, b_deg, want_deg: float = 30.0) -> np.ndarray:
    """``b`` moved along the line from ``a`` so that the gaze turns by exactly ``want_deg``."""
    a, b = np.array(a_deg, dtype=float), np.array(b_deg, dtype=float)
    lo, hi = 0.2, 3.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if gaze_shift_deg(ctrl, a, a + mid * (b - a)) < want_deg:
            lo = mid
        else:
            hi = mid
    return a + 0.5 * (lo + hi) * (b - a)


def bench_settling(scenario: str, view: str) -> list[tuple[str, float, float, float]]:
    robot = load_knowledge(scenario).robot
    rows = []
    shifts = {"pan": ((-15, 30), (15, 30)), "tilt": ((0, 5), (0, 35)), "diagonal": ((-10, 15), (10, 36))}
    for name, (a, b) in shifts.items():
        ctrl = HeadController(robot, view)
        b = exact_shift(ctrl, a, b)
        plant = NeckPlant(robot.limits, *np.radians(a))
        px_rad = float(np.arctan2(2.0, ctrl.aim.camera.K[0, 0]))
        settle(ctrl, plant, point_on_gaze(ctrl, *np.radians(a)), px_rad)
        T, t_px, t_deg = settle(ctrl, plant, point_on_gaze(ctrl, *np.radians(b)), px_rad)
        label = f"{name} {gaze_shift_deg(ctrl, a, b):.1f} deg (pan {b[0] - a[0]:+.1f}, tilt {b[1] - a[1]:+.1f})"
        rows.append((label, T, t_px, t_deg))
    return rows


def bench_timing(scenario: str, view: str, seconds: float) -> dict[str, float]:
    """The controller as the body of the runtime's periodic task (``runtime.tasks.Task``, 10 ms)."""
    robot = load_knowledge(scenario).robot
    ctrl = HeadController(robot, view)
    targets = [np.array([0.78, 0.30, 0.81]), np.array([0.80, -0.30, 0.795]), np.array([0.70, -0.02, 0.785])]
    costs: list[float] = []
    state = {"k": 0, "q": np.array([0.0, np.radians(32.0)]), "v": np.zeros(2)}
    t_start = time.perf_counter()

    def body() -> None:
        t0 = time.perf_counter()
        k = state["k"]
        if k % 40 == 0:
            ctrl.set_target(targets[(k // 40) % len(targets)])
        ctrl.measure(state["q"], state["v"])
        cmd = ctrl.tick(t0 - t_start)
        state["q"], state["v"], state["k"] = cmd.position_rad, cmd.velocity_rad_s, k + 1
        costs.append(time.perf_counter() - t0)

    stopping = threading.Event()
    task = Task(
        "control", body, stopping, RateLimitedLog(logging.getLogger("shared_attention.bench.head_ctrl")), period_s=DT
    )
    task.timer.keep_periods = 1_000_000
    task.start()
    time.sleep(seconds)
    stopping.set()
    task.join(1.0)
    periods = np.array(task.timer.periods)
    dev = np.abs(periods - DT)
    cost = np.array(costs)
    return {
        "ticks": task.timer.cycles,
        "mean_period_ms": periods.mean() * 1e3,
        "std_ms": task.timer.jitter_s * 1e3,
        "p99_dev_ms": percentile(dev, 99) * 1e3,
        "max_dev_ms": dev.max() * 1e3,
        "overruns": task.timer.overruns,
        "tick_mean_ms": cost.mean() * 1e3,
        "tick_p99_ms": percentile(cost, 99) * 1e3,
        "tick_max_ms": cost.max() * 1e3,
    }


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(
        prog="shared-attention bench head_ctrl",
        description="head_ctrl's settling time of 30 deg gaze shifts, and its control loop's real timing.",
    )
    ap.add_argument("--scenario", default="face_to_face", help="the scenario whose robot is used")
    ap.add_argument("--view", default="view", help="the robot camera whose view is aimed (default view)")
    ap.add_argument("--duration", type=float, default=5.0, help="real-time timing run (s)")
    add_json_argument(ap, "the settling rows and the control loop's timing row")
    args = ap.parse_args(argv)
    with JsonOut(args.json) as out:
        return _main(args, out)


def _main(args, out: JsonOut) -> int:
    rows = []

    print(f"head_ctrl settling, {args.scenario}, view {args.view!r}, sim.neck.NeckPlant at 100 Hz (simulated time)")
    print(f"{'30 deg gaze shift':<44}{'plan s':>8}{'2 px s':>8}{'0.1 deg s':>11}")
    for name, T, t_px, t_deg in bench_settling(args.scenario, args.view):
        print(f"{name:<44}{T:>8.3f}{t_px:>8.3f}{t_deg:>11.3f}")
        rows.append({"case": name, "plan_s": T, "settle_2px_s": t_px, "settle_0p1deg_s": t_deg})
    r = bench_timing(args.scenario, args.view, args.duration)
    print(f"\nhead_ctrl control loop, real time, {args.duration:g} s at 100 Hz, target jumps every 0.4 s")
    print(
        f"{'ticks':>7}{'mean ms':>9}{'std ms':>8}{'p99 |dev| ms':>14}{'max |dev| ms':>14}{'overruns':>10}"
        f"{'tick mean ms':>14}{'tick p99 ms':>13}{'tick max ms':>13}{'goal mean':>12}{'meets':>6}"
    )
    goal, meets = goal_cells(GOAL_PERIOD_MS, r["mean_period_ms"])
    print(
        f"{r['ticks']:>7}{r['mean_period_ms']:>9.3f}{r['std_ms']:>8.3f}{r['p99_dev_ms']:>14.3f}"
        f"{r['max_dev_ms']:>14.3f}{r['overruns']:>10}{r['tick_mean_ms']:>14.3f}{r['tick_p99_ms']:>13.3f}"
        f"{r['tick_max_ms']:>13.3f}{goal:>12}{meets:>6}"
    )
    rows.append({"case": "control loop", **r, **goal_fields(GOAL_PERIOD_MS, r["mean_period_ms"])})
    out.write(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
