"""The controller in closed loop with a neck plant: centring after settling, limits, bad input.

Two plants: an ideal one (the measured joints are the last command) and the simulator's
``sim.neck.NeckPlant`` (a double integrator tracking the set-points under the same limits).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.modules.head_ctrl.look_at import TargetRejected, make_aim
from shared_attention.scene.robot import NeckLimits
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import invert, transform_points
from shared_attention.sim.neck import NeckPlant

ROBOT = load_knowledge("face_to_face").robot
LIM = ROBOT.limits
DT = 0.01
TABLE = [np.array([x, y, z]) for x, y, z in itertools.product((0.55, 0.8, 1.1), (-0.55, 0.0, 0.55), (0.74, 0.9))]


class Loop:
    """The controller against a plant at 100 Hz in simulated time; records every command."""

    def __init__(self, view: str = "view", plant: str = "ideal", start=(0.0, 0.56)) -> None:
        self.ctrl = HeadController(ROBOT, view)
        self.t = 0.0
        self.q = np.array(start, dtype=float)
        self.v = np.zeros(2)
        self.plant = NeckPlant(LIM, *start) if plant == "sim" else None
        self.cmds: list[np.ndarray] = []

    def run(self, seconds: float, target=None) -> None:
        for _ in range(int(round(seconds / DT))):
            if callable(target):
                self.ctrl.set_target(target(self.t))
            self.ctrl.measure(self.q, self.v)
            cmd = self.ctrl.tick(self.t)
            self.cmds.append(cmd.position_rad)
            if self.plant is None:
                self.q, self.v = cmd.position_rad.copy(), cmd.velocity_rad_s.copy()
            else:
                self.plant.command(["pan", "tilt"], list(cmd.position_rad), list(cmd.velocity_rad_s))
                self.plant.step(DT)
                self.q, self.v = self.plant.q.copy(), self.plant.v.copy()
            self.t += DT

    def pixel_error(self, p_world: np.ndarray) -> float:
        cam = self.ctrl.aim.camera
        T = ROBOT.T_world_head(*self.q) @ cam.T_head_camera
        uv = cam.project(transform_points(invert(T), p_world))[0]
        return float(np.linalg.norm(uv - [(cam.width - 1) / 2.0, (cam.height - 1) / 2.0]))

    def assert_within_limits(self, lim: NeckLimits = LIM) -> None:
        p = np.array(self.cmds)
        v = np.diff(p, axis=0) / DT
        a = np.diff(v, axis=0) / DT
        for j, (lo, hi) in enumerate((lim.pan_rad, lim.tilt_rad)):
            assert p[:, j].min() >= lo - 1e-12 and p[:, j].max() <= hi + 1e-12
        assert np.abs(v).max() <= lim.velocity_rad_s * (1 + 1e-6)
        assert np.abs(a).max() <= lim.acceleration_rad_s2 * (1 + 1e-6)


@pytest.mark.parametrize("view, plant", [("view", "ideal"), ("left", "ideal"), ("left", "sim"), ("right", "sim")])
def test_targets_across_the_table_end_up_within_2px_of_the_image_centre(view: str, plant: str) -> None:
    loop = Loop(view, plant)
    for p in TABLE:
        sol = loop.ctrl.set_target(p)
        assert not sol.clamped
        loop.run(1.5)
        assert loop.pixel_error(p) < 2.0, (p, loop.pixel_error(p))
    loop.assert_within_limits()


def test_a_moving_target_is_followed_with_replanning_and_limits_hold() -> None:
    loop = Loop("view", "sim")

    def target(t: float) -> np.ndarray:  # a hand sweeping over the table at up to 0.6 m/s
        return np.array([0.8, 0.5 * np.sin(1.2 * t), 0.80 + 0.05 * np.cos(2.0 * t)])

    loop.run(6.0, target)
    loop.assert_within_limits()
    loop.run(0.01, lambda t: target(6.0))  # then the hand stops
    loop.run(1.5)
    assert loop.pixel_error(target(6.0)) < 2.0


def test_jumping_targets_including_unreachable_ones_never_exceed_the_limits() -> None:
    loop = Loop("view", "ideal")
    rng = np.random.default_rng(7)
    for _ in range(25):
        p = rng.uniform([-2.0, -2.0, 0.0], [2.0, 2.0, 3.0])
        try:
            loop.ctrl.set_target(p)
        except TargetRejected:
            continue
        loop.run(float(rng.uniform(0.02, 0.6)))  # re-targeted mid-move, often at full speed
    loop.assert_within_limits()


def test_a_target_behind_the_robot_is_clamped_reported_and_the_head_stays_in_range() -> None:
    loop = Loop("view", "sim")
    sol = loop.ctrl.set_target(np.array([-1.6, -0.4, 1.2]))
    assert sol.clamped and "outside the limits" in sol.reason
    loop.run(2.0)
    loop.assert_within_limits()
    assert loop.ctrl.settled(np.radians(0.2))  # arrived at the nearest reachable gaze
    assert np.allclose(loop.q, [sol.pan_rad, sol.tilt_rad], atol=np.radians(0.2))
    assert loop.q[0] == pytest.approx(LIM.pan_rad[0], abs=np.radians(0.2))


@pytest.mark.parametrize("bad", ["nan", "camera"])
def test_a_bad_target_is_rejected_and_the_head_holds_still(bad: str) -> None:
    loop = Loop("view", "sim")
    loop.ctrl.set_target(TABLE[4])
    loop.run(1.5)
    q_before, goal_before = loop.q.copy(), loop.ctrl.goal_rad.copy()
    n = len(loop.cmds)
    p_bad = [np.nan, 0.0, 0.8] if bad == "nan" else ROBOT.T_world_view(*loop.q)[:3, 3]
    with pytest.raises(TargetRejected):
        loop.ctrl.set_target(p_bad)
    loop.run(1.0)
    assert np.array_equal(loop.ctrl.goal_rad, goal_before)
    assert np.abs(np.array(loop.cmds[n:]) - loop.cmds[n - 1]).max() < 1e-12  # not one command moved
    assert np.abs(loop.q - q_before).max() < 1e-6


def test_a_bad_target_mid_move_does_not_change_the_motion() -> None:
    runs = []
    for inject in (False, True):
        loop = Loop("view", "ideal")
        loop.ctrl.set_target(TABLE[0])
        loop.run(0.2)
        if inject:
            with pytest.raises(TargetRejected):
                loop.ctrl.set_target([0.7, np.inf, 0.8])
        loop.run(0.8)
        runs.append(np.array(loop.cmds))
    assert np.array_equal(runs[0], runs[1])


def test_narrowed_limits_are_obeyed_and_wider_than_hardware_refused() -> None:
    loop = Loop("view", "ideal")
    slow = NeckLimits((np.radians(-20), np.radians(20)), LIM.tilt_rad, 0.5, 2.0)
    loop.ctrl.set_limits(slow)
    sol = loop.ctrl.set_target(TABLE[0])  # needs about -40 deg of pan: now clamped
    assert sol.clamped
    loop.run(3.0)
    loop.assert_within_limits(slow)
    assert loop.q[0] == pytest.approx(np.radians(-20), abs=1e-6)
    with pytest.raises(ValueError, match="hardware"):
        loop.ctrl.set_limits(NeckLimits(LIM.pan_rad, LIM.tilt_rad, 5.0, LIM.acceleration_rad_s2))
    with pytest.raises(ValueError, match="outside the new range"):
        loop.ctrl.set_limits(NeckLimits((0.0, np.radians(20)), LIM.tilt_rad, 1.0, 2.0))


def test_hold_brakes_smoothly_mid_move_and_stays() -> None:
    loop = Loop("view", "ideal")
    loop.ctrl.set_target(TABLE[-1])
    loop.run(0.15)
    p_hold, v_hold = loop.q.copy(), loop.v.copy()
    assert np.abs(v_hold).max() > 0.5  # really mid-move
    loop.ctrl.hold()
    loop.run(1.0)
    loop.assert_within_limits()
    p = np.array(loop.cmds)
    assert np.abs(p[-30:] - p[-1]).max() < 1e-12  # at rest
    travel = np.abs(p[-1] - p_hold)
    assert np.all(travel <= 0.75 * v_hold**2 / LIM.acceleration_rad_s2 + 1e-6)  # a smooth stop, no detour
    goal = np.array([loop.ctrl.goal_rad[0], loop.ctrl.goal_rad[1]])
    assert np.allclose(p[-1], goal) and loop.ctrl.target is None  # the target is dropped


def test_the_robot_moved_elsewhere_is_picked_up_without_a_jump() -> None:
    loop = Loop("view", "ideal")
    loop.ctrl.set_target(TABLE[2])
    loop.run(1.0)
    loop.q = loop.q + np.radians([15.0, -10.0])  # pushed by hand
    n = len(loop.cmds)
    loop.run(1.5)
    assert loop.ctrl.resyncs == 1
    first = loop.cmds[n]
    assert np.abs(first - (loop.cmds[n - 1] + np.radians([15.0, -10.0]))).max() < 0.03
    assert loop.pixel_error(TABLE[2]) < 2.0


def test_no_command_before_the_first_joint_state() -> None:
    ctrl = HeadController(ROBOT)
    ctrl.set_target(TABLE[0])
    assert ctrl.tick(0.0) is None
    ctrl.measure([0.0, 0.5])
    assert ctrl.tick(0.01) is not None
    with pytest.raises(ValueError, match="2 finite"):
        ctrl.measure([np.nan, 0.0])


def test_aim_views() -> None:
    assert make_aim(ROBOT, "left").origin_head[1] == pytest.approx(0.06)
    with pytest.raises(ValueError, match="unknown view"):
        make_aim(ROBOT, "middle")
