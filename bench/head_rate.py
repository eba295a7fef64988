"""head_ctrl's move rate: the neck's path with a command every ``MOVE_PERIOD_S`` against every 10 ms.

The controller against the simulator's neck plant (``sim.neck.NeckPlant``, stepped at 100 Hz, its
steps 3 ms after the control ticks; simulated time at 1 ms resolution): a gaze shift of 30 deg in
pan, one of 20 deg on the diagonal, two small re-aims (0.1 and 0.15 deg), and a shift retargeted
mid-move four times (the last three as a moving target's). For each, the plant's joints with a
command every 10 ms (the plan as it is) and every ``MOVE_PERIOD_S`` (the plan ``COMMAND_LEAD_S``
ahead, and without the lead): the ticks, the largest difference of the joints along the way, and
the time to settle within 0.05 deg. A new target ticks at once in both (an input wakes the task).
The same plant with its steps 5 ms later shows how much the 100 Hz path itself moves with the phase.

    python -m shared_attention.bench.head_rate [--scenario face_to_face]
"""

from __future__ import annotations

import math

import numpy as np
from shared_attention.modules.head_ctrl.component import COMMAND_LEAD_S, CONTROL_PERIOD_S, MOVE_PERIOD_S
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.modules.head_ctrl.look_at import aim_world
from shared_attention.runtime.cli_args import CommandParser
from shared_attention.scene.robot import RobotModel
from shared_attention.scene.scenario import load_knowledge
from shared_attention.sim.neck import NeckPlant

PLANT_DT_S = 0.01
STEP_S = 0.001  # the simulation's resolution
HOLD_S = 0.1
START_DEG = (0.0, 10.0)
#: (time s, (pan deg, tilt deg) whose gaze point at 1.5 m becomes the target)
CASES: dict[str, list[tuple[float, tuple[float, float]]]] = {
    "pan 30 deg": [(0.1, (30.0, 10.0))],
    "diagonal 20 deg": [(0.1, (12.0, 26.0))],
    "small re-aims": [(0.1, (0.1, 10.05)), (0.5, (0.25, 10.1))],
    "retargeted": [(0.1, (30.0, 10.0)), (0.35, (-10.0, 20.0)), (0.5, (-12.0, 21.0)), (0.53, (-13.0, 21.2))],
}


def gaze_point(robot: RobotModel, ctrl: HeadController, pan_deg: float, tilt_deg: float) -> np.ndarray:
    o, d = aim_world(robot, ctrl.aim, math.radians(pan_deg), math.radians(tilt_deg))
    return o + 1.5 * d


def run(
    robot: RobotModel,
    events: list[tuple[float, tuple[float, float]]],
    period_s: float,
    lead_s: float,
    duration_s: float = 2.0,
    plant_phase_s: float = 0.003,
) -> tuple[np.ndarray, int]:
    """The plant's joints (rad) every ``STEP_S``, and the control ticks: a tick every ``period_s``
    while the plan runs (its command ``lead_s`` ahead), every ``HOLD_S`` once its goal was sent."""
    ctrl = HeadController(robot)
    plant = NeckPlant(robot.limits, *np.radians(START_DEG))
    pending = list(events)
    next_tick, next_step, ticks, q = 0.0, plant_phase_s, 0, []
    for k in range(int(round(duration_s / STEP_S))):
        t = k * STEP_S
        woken = False
        while pending and pending[0][0] <= t + 1e-9:
            ctrl.set_target(gaze_point(robot, ctrl, *pending.pop(0)[1]))
            woken = True
        if woken or t >= next_tick - 1e-9:
            ctrl.measure(plant.q, plant.v)
            cmd = ctrl.tick(t, lead_s)
            plant.command(["pan", "tilt"], cmd.position_rad.tolist(), cmd.velocity_rad_s.tolist())
            ticks += 1
            rest = ctrl.at_rest(t + lead_s)
            next_tick = t + (HOLD_S if rest else CONTROL_PERIOD_S if ctrl.pending() else period_s)
        if t >= next_step - 1e-9:
            plant.step(PLANT_DT_S)
            next_step += PLANT_DT_S
        q.append(plant.q.copy())
    return np.array(q), ticks


def settle_s(q: np.ndarray, tol_deg: float = 0.05) -> float:
    """When the joints last were further than ``tol_deg`` from where they end."""
    far = np.nonzero(np.degrees(np.max(np.abs(q - q[-1]), axis=1)) > tol_deg)[0]
    return (far[-1] + 1) * STEP_S if far.size else 0.0


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(prog="shared-attention bench head_rate", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="face_to_face")
    args = ap.parse_args(argv)
    robot = load_knowledge(args.scenario).robot
    print(
        f"head_ctrl move rate, {args.scenario}: commands every {MOVE_PERIOD_S * 1e3:.0f} ms "
        f"({COMMAND_LEAD_S * 1e3:.0f} ms ahead) against every {CONTROL_PERIOD_S * 1e3:.0f} ms, "
        "sim.neck.NeckPlant at 100 Hz"
    )
    print(
        f"  {'case':18s} {'ticks 10 ms':>11s} {'ticks':>6s} {'off (deg)':>9s} {'no lead':>8s} "
        f"{'settle 10 ms':>12s} {'settle':>7s} {'phase':>6s}"
    )
    for name, events in CASES.items():
        base, n_base = run(robot, events, CONTROL_PERIOD_S, 0.0)
        q, n = run(robot, events, MOVE_PERIOD_S, COMMAND_LEAD_S)
        q_no_lead, _ = run(robot, events, MOVE_PERIOD_S, 0.0)
        other_phase, _ = run(robot, events, CONTROL_PERIOD_S, 0.0, plant_phase_s=0.008)
        off = float(np.degrees(np.max(np.abs(q - base))))
        off_no_lead = float(np.degrees(np.max(np.abs(q_no_lead - base))))
        phase = float(np.degrees(np.max(np.abs(other_phase - base))))
        print(
            f"  {name:18s} {n_base:11d} {n:6d} {off:9.3f} {off_no_lead:8.3f} "
            f"{settle_s(base) * 1e3:9.0f} ms {settle_s(q) * 1e3:4.0f} ms {phase:6.3f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
