"""head_ctrl pays only for work: the controller says when a tick has nothing to do, and the
component's control task then rests (ticking only to hold) until an input wakes it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.messages import HeadTarget
from shared_attention.modules.head_ctrl.component import HOLD_PERIOD_S, MOVE_PERIOD_S
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.scene.scenario import load_knowledge
from shared_attention.sim.neck import NeckPlant

from tests.test_head_ctrl_component import Rig, rig  # noqa: F401 (the fixture: head_ctrl against a plant)
from tests.waiting import wait_until

ROBOT = load_knowledge("face_to_face").robot
DT = 0.01


def closed_loop(ctrl: HeadController, plant: NeckPlant, t_s: float, n: int) -> tuple[float, list[bool]]:
    """``n`` ticks of the controller against the plant; each tick's ``at_rest`` after it."""
    rest = []
    for _ in range(n):
        ctrl.measure(plant.q, plant.v)
        cmd = ctrl.tick(t_s)
        plant.command(["pan", "tilt"], list(cmd.position_rad), list(cmd.velocity_rad_s))
        plant.step(DT)
        t_s += DT
        rest.append(ctrl.at_rest(t_s))
    return t_s, rest


def test_at_rest_from_the_plans_end_and_the_plant_creeps_onto_the_held_command() -> None:
    plant = NeckPlant(ROBOT.limits, 0.0, np.radians(32.0))
    ctrl = HeadController(ROBOT)
    assert not ctrl.at_rest(0.0)  # no measurement yet: nothing planned
    t, rest = closed_loop(ctrl, plant, 0.0, 5)
    assert all(rest)  # still, no target: nothing to do
    ctrl.set_target([1.5, 0.6, 1.2])
    assert not ctrl.at_rest(t)  # a re-plan is pending
    t0 = t
    t, rest = closed_loop(ctrl, plant, t, 100)
    first = rest.index(True)
    assert not any(rest[:first]) and all(rest[first:])  # busy through the move, then at rest for good
    t_rest = t0 + (first + 1) * DT  # at_rest is asked after each tick, a period on
    assert ctrl.plan.done(t_rest) and not ctrl.plan.done(t_rest - DT)  # from the plan's end, not later
    for _ in range(100):  # no more commands: the plant follows the last one
        plant.step(DT)
    assert np.max(np.abs(plant.q - ctrl.goal_rad)) <= 1e-3  # rad
    assert np.max(np.abs(plant.v)) <= 0.02  # rad/s


def test_a_measurement_is_off_the_command_only_beyond_the_resync_distance() -> None:
    plant = NeckPlant(ROBOT.limits, 0.1, 0.2)
    ctrl = HeadController(ROBOT)
    assert ctrl.off_command(plant.q)  # nothing commanded yet: the first measurement is work
    closed_loop(ctrl, plant, 0.0, 3)
    q = ctrl.guard.p.copy()
    assert not ctrl.off_command(q + [0.5 * ctrl.resync_rad, 0.0])  # the tick would send the same
    assert ctrl.off_command(q + [0.0, 1.5 * ctrl.resync_rad])  # pushed: the tick starts from it


@pytest.mark.system
def test_the_control_task_rests_between_inputs_and_wakes_on_each(rig: Rig) -> None:  # noqa: F811
    shell = rig.shell
    task = next(t for t in shell._tasks if t.name == "control")
    wait_until(lambda: shell.resting, 5.0, "the control task to rest at the start (a still neck, no target)")

    def rates(window_s: float = 1.0) -> tuple[float, float]:
        c0, n0 = task.timer.cycles, rig.commands
        time.sleep(window_s)
        return (task.timer.cycles - c0) / window_s, (rig.commands - n0) / window_s

    ticks_hz, commands_hz = rates()
    hold_hz = 1.0 / HOLD_PERIOD_S
    assert 0.5 * hold_hz <= ticks_hz <= 2.0 * hold_hz, ticks_hz  # holding: HOLD_PERIOD_S, not 100 Hz
    assert commands_hz >= 0.5 * hold_hz, commands_hz  # the hold command keeps coming
    # a head target wakes it: every MOVE_PERIOD_S while the neck moves, then it rests again, on the target
    target = [0.78, 0.30, 0.81]
    ht = HeadTarget(
        stamp_ns=time.time_ns(), seq=1, source="geo", person="alice", element_id=1, name="toolbox", p_world=target
    )
    rig.pub_ht.put(encode(ht))
    wait_until(lambda: not shell.resting, 1.0, "the head target to wake the control task")
    moving_hz, _ = rates(0.3)
    assert moving_hz > 0.6 / MOVE_PERIOD_S, moving_hz
    wait_until(lambda: shell.resting, 8.0, "the control task to rest once the move has ended")
    # resting, the plant creeps onto the held command: the target comes to the image centre
    wait_until(lambda: shell.resting and rig.pixel_error(target) < 2.0, 2.0, "the head on target, resting")
    # a push away from the command (by hand, a blocked joint) wakes it through the joint state
    resyncs = shell.ctrl.resyncs
    with rig.lock:
        rig.plant.q = rig.plant.q + [0.3, 0.0]
    wait_until(lambda: shell.ctrl.resyncs > resyncs, 2.0, "the push to be noticed (a re-synchronisation)")
    wait_until(lambda: shell.resting and rig.pixel_error(target) < 2.0, 8.0, "the head back on target, resting")
