"""The head_ctrl component: wires the controller codel to ports, services and rerun.

Modes: ``follow`` (the default: the target attention_behaviour selects, modules/head_ctrl/selector.py:
GEO's head target of the followed person, straight from GEO, or the behaviour's own point),
``look_at`` (the activity's point), ``hold`` (after ``stop``, an interrupted or finished
``look_at``). The control task ticks every ``MOVE_PERIOD_S`` (20 ms; 10 ms while a re-plan waits or
the guard limits) while there is work: read the joint state, take a new target in follow mode,
tick the controller, publish the joint command (the plan ``COMMAND_LEAD_S`` ahead), log to rerun.
Once the plan's goal was sent (``HeadController.at_rest``) it ticks only every
``HOLD_PERIOD_S`` (the hold command, stale selectors, the holding status) until an input wakes
it: a head target or behaviour state that changes the point to follow (beyond a dead-band of half
the tolerance: ``FOLLOW_DEADBAND_OF_TOLERANCE``), a service call. The joint state is a pull port,
read by each tick: a neck away from the command (a push, a blocked joint) ends the rest at the next
hold tick. ``follow_latency`` reports marker frame -> GEO head target followable here, for each
one: when it arrives while selected, or when a switch to follow selects it (then the path had
attention_behaviour's hop).
"""

from __future__ import annotations

import math
import threading
from collections import deque

import numpy as np
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces.components import HEAD_CTRL
from shared_attention.interfaces.messages import BehaviourState, HeadTarget, JointCommand, JointState
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.modules.head_ctrl.look_at import TargetRejected, aim_world, within_deadband
from shared_attention.modules.head_ctrl.selector import Pick, TargetSelector
from shared_attention.runtime.component import ComponentShell, ServiceError
from shared_attention.runtime.config_error import ConfigError
from shared_attention.runtime.recording import log_every
from shared_attention.scene.joints import neck_joints
from shared_attention.scene.robot import JOINT_NAMES, NeckLimits


def limits_from_value(current: NeckLimits, value: dict) -> NeckLimits:
    """New limits from the ``limits`` attribute's validated value (interfaces/components.py): any
    of velocity_rad_s, acceleration_rad_s2, pan_deg (lo, hi), tilt_deg (lo, hi); the others stay."""

    def pair(key: str, now: tuple[float, float]) -> tuple[float, float]:
        return now if key not in value else (math.radians(value[key][0]), math.radians(value[key][1]))

    return NeckLimits(
        pair("pan_deg", current.pan_rad),
        pair("tilt_deg", current.tilt_rad),
        value.get("velocity_rad_s", current.velocity_rad_s),
        value.get("acceleration_rad_s2", current.acceleration_rad_s2),
    )


def limits_dict(lim: NeckLimits) -> dict:
    return {
        "pan_deg": [math.degrees(x) for x in lim.pan_rad],
        "tilt_deg": [math.degrees(x) for x in lim.tilt_rad],
        "velocity_rad_s": lim.velocity_rad_s,
        "acceleration_rad_s2": lim.acceleration_rad_s2,
    }


#: follow_latency keeps the last this many GEO targets followed (about 5 minutes at 30 Hz).
FOLLOW_LATENCY_SAMPLES = 10000
#: The control task's period while the neck moves (s, system time).
CONTROL_PERIOD_S = HEAD_CTRL.task("control").period_s
#: While the neck moves, the control task ticks this often (s, system time), an input earlier: a
#: held set-point leads the plan by ``COMMAND_LEAD_S``, so the neck's path stays that of 100 Hz
#: commands within ~0.15 deg (the plant's own phase against the ticks moves it by ~0.8 deg at
#: speed) and arrives as before, at half the wake-ups and puts (bench/head_rate.py).
MOVE_PERIOD_S = 0.02
#: A command sent for ``MOVE_PERIOD_S`` is the plan this far ahead of the tick (s): the held
#: set-point then sits near the middle of the path it stands for (0.7 of the time it is held
#: beyond a control period, the least deviation against ``sim.neck.NeckPlant``).
COMMAND_LEAD_S = 0.7 * (MOVE_PERIOD_S - CONTROL_PERIOD_S)
#: While the neck rests, the control task ticks this often (s, system time): the hold command keeps
#: the robot's command watchdog and the loop's health check (commands fresh within 0.3 s) fed, and a
#: selector gone stale (0.5 s) or a target gone quiet (the holding status) is seen within it.
HOLD_PERIOD_S = 0.1
#: In follow mode, a point seen within this fraction of ``--tolerance-deg`` of the point aimed at
#: is no new target: no re-plan, no wake-up of a resting control task. The gaze then stays within
#: the tolerance look_at calls done, and a face's sway and the mocap's noise (~0.5 mm a 30 Hz step,
#: 4-7 mm over 10 s at 1.5 m) no longer keep the neck moving at 100 Hz.
FOLLOW_DEADBAND_OF_TOLERANCE = 0.5
#: The state's info (mode, status, gaze error) is refreshed this often (s; 10 Hz).
INFO_PERIOD_S = 0.1
#: In follow mode, no head target for longer than this (s) is reported as holding.
HOLDING_AFTER_S = 1.0
#: The gaze arrow goes to rerun once every this many logged ticks (2 Hz at the default 10 Hz logging).
GAZE_ARROW_EVERY_LOGS = 5
#: A row of the neck's plot whose angles (deg) all moved less than this since its last point is not
#: logged (a resting neck's plot costs nothing), unless ``RR_KEEP_S`` passed: it reaches the present.
RR_STEP_DEG = 1e-3
#: The target is drawn again when it moved by more than this along an axis (m), or changed name.
RR_TARGET_STEP_M = 0.005
#: The plot gets a point at least this often (s) while the control task ticks.
RR_KEEP_S = 1.0
#: The neck's plot: one entity of seven series (deg; NaN: not known yet), so that the recording's
#: flush sends one column a second for head_ctrl, not seven (~0.4 ms each on the 2-core machine).
RR_NECK_PATH = "head_ctrl/neck_deg"
RR_NECK_SERIES = (
    "pan commanded",
    "tilt commanded",
    "pan measured",
    "tilt measured",
    "pan goal",
    "tilt goal",
    "gaze error",
)


def plot_news(last: tuple[int, tuple[float, ...]] | None, row: tuple[float, ...], now_ns: int) -> bool:
    """Whether a row of the plot is worth a point: the first, one with an angle that moved
    ``RR_STEP_DEG`` or more (or became known) since the last point ``last`` (stamp_ns, row), or
    one ``RR_KEEP_S`` after it."""
    if last is None or now_ns - last[0] >= RR_KEEP_S * 1e9:
        return True
    return any(abs(a - b) >= RR_STEP_DEG or math.isnan(a) != math.isnan(b) for a, b in zip(row, last[1], strict=True))


class HeadCtrl(ComponentShell):
    declaration = HEAD_CTRL

    def setup(self) -> None:
        robot = self.knowledge.robot
        self.ctrl = HeadController(robot, view=self.args.view, period_s=CONTROL_PERIOD_S)
        self.lock = threading.Lock()
        self.mode = "follow"
        self.target_key: tuple | None = None
        self.target_name = ""
        self.last_clamped: bool | None = None
        self.logged_target: np.ndarray | None = None  # the target last drawn, and its name
        self.logged_name = ""
        self.plotted: tuple[int, tuple[float, ...]] | None = None  # (stamp_ns, row) of the plot's last point
        self.arrow_meas: np.ndarray | None = None  # the joints of the last gaze arrow logged
        self._stamped = False  # this logging tick has set the recording's time
        self._gaze_key: tuple | None = None  # (measured pan, tilt, target x, y, z) of _gaze_err
        self._gaze_err: float | None = None
        self.ticks = 0
        self.measured_js: JointState | None = None  # the joint state the controller measured last
        self.logs = 0
        self.resting = False  # the control task sleeps until an input (idle_control)
        self.followed: tuple | None = None  # (source, name, p_world) of the pick followed last
        self.next_info_ns = 0
        self.next_log_ns = 0
        self.selector = TargetSelector()
        self.deadband_rad = FOLLOW_DEADBAND_OF_TOLERANCE * math.radians(self.args.tolerance_deg)
        # the aim's origin at the zero posture: the range for the dead-band (it moves by a few cm
        # with the joints, a few per cent of a target's range)
        self.aim_origin = tuple(float(x) for x in aim_world(robot, self.ctrl.aim, 0.0, 0.0)[0])
        self.follow_lat_ms: deque[float] = deque(maxlen=FOLLOW_LATENCY_SAMPLES)
        self.t0_ns = self.clock.now_ns()  # plans run on seconds since start: full float precision
        self.info["mode"] = self.mode
        self.info["view"] = self.args.view
        # GEO publishes a head target per person: the robot follows one of them (the knowledge's
        # first person unless --follow-person says), the others' targets are kept but not followed
        names = [p.name for p in self.knowledge.persons]
        self.follow_person = self.args.follow_person or names[0]
        if self.follow_person not in names:
            raise ConfigError(
                f"--follow-person {self.follow_person!r}: not a person of the knowledge ({', '.join(names)})"
            )
        self.selector.fallback_person = self.follow_person
        self.info["follow_person"] = self.follow_person
        self.ros_neck = self._ros_neck() if self.args.robot == "ros2" else None
        self.log_every = log_every(self.args, self.args.rr_every)
        if self.rr is not None:  # the drawings' styling, once: each logging tick sends only what moved
            magenta = [255, 0, 255]
            self.rr.log("world/head_ctrl/target", rr.Points3D.from_fields(radii=0.015, colors=magenta), static=True)
            self.rr.log("world/head_ctrl/gaze", rr.Arrows3D.from_fields(colors=magenta), static=True)
            self.rr.log(RR_NECK_PATH, rr.SeriesLines.from_fields(names=list(RR_NECK_SERIES)), static=True)

    def _ros_neck(self):
        """``--robot ros2``: /joint_states in, /<controller>/joint_trajectory out (ros2_neck.py)."""
        from shared_attention.modules.head_ctrl.ros2_neck import RosNeck
        from shared_attention.runtime import ros2_codec, ros2_wire

        a = self.args
        try:
            neck = RosNeck(
                self.session,
                ros2_wire.domain_of(a.ros_domain),
                self.clock.now_ns,
                lambda kind, detail: self.reject("joint_state", detail, kind),
                self._on_robot_joint_state,
                controller=a.ros_controller,
                ros_joints=ros2_codec.ros_joint_names(a.ros_joints),
                period_s=MOVE_PERIOD_S,
                use_sim_time=a.use_sim_time,
                neck_action=a.neck_action,
            )
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.info["robot"] = f"ros2: /joint_states -> {neck.trajectory_topic}"
        return neck

    def _on_robot_joint_state(self, msg: JointState) -> None:
        """A good /joint_states sample (Zenoh thread): on our joint_state port for the components
        that need the neck's state, and a wake-up for the control task as from the port."""
        self.publish("joint_state", msg)
        self._wake_if_pushed(msg)

    def teardown(self) -> None:
        if self.ros_neck is not None:
            self.ros_neck.close()

    # --- in ports (Zenoh thread: store only) ---------------------------------------------------

    def on_head_target(self, msg: HeadTarget) -> None:
        now = self.clock.now_ns()
        with self.lock:
            if msg.clock_unsynced:  # stamped in an unknown time base (runtime/timesync.py): stale, hold
                self.info["unsynced_targets"] = str(int(self.info.get("unsynced_targets", "0")) + 1)
                return
            followed = self.selector.picks_geo_of(msg.person, now)
            self._timed(self.selector.on_geo(msg, now), now)
            # another person's target changes nothing followed now (a selector gone stale: the next tick)
            news = followed and self._news(now)
        if news:
            self.wake("control")

    def on_behaviour(self, msg: BehaviourState) -> None:
        now = self.clock.now_ns()
        with self.lock:
            self._timed(self.selector.on_behaviour(msg, now), now)
            news = self._news(now)
        if news:
            self.wake("control")

    def _news(self, now_ns: int) -> bool:
        """Whether the target to follow now differs from the one followed (under the lock): only
        then does an input wake a resting control task."""
        return self._is_news(self.selector.pick(now_ns))

    def _is_news(self, pick: Pick | None) -> bool:
        if self.mode != "follow":
            return False  # look_at ticks anyway; hold ignores the inputs
        return pick is not None and pick.key != self.target_key and not self._same_target(pick)

    def _same_target(self, pick: Pick) -> bool:
        """The pick is the followed target, its point within the dead-band of the point aimed at
        (``FOLLOW_DEADBAND_OF_TOLERANCE``): nothing to re-plan (under the lock)."""
        was, aimed = self.followed, self.ctrl.target
        if was is None or (pick.source, pick.name) != was[:2] or (pick.p_world is None) != (was[2] is None):
            return False
        if pick.p_world is None:
            return True  # still nothing to look at: keep holding
        return aimed is not None and within_deadband(pick.p_world, aimed, self.aim_origin, self.deadband_rad)

    def _wake_if_pushed(self, msg: JointState) -> None:
        """A robot's joint state while the control task rests: wake it when the neck is not where
        it was told to be (the first measurement, a push, a blocked joint, a bad message for the
        task to reject). The joint_state port is a pull port: there the hold ticks see it."""
        if not self.resting:
            return
        try:
            p, v = neck_joints(msg)
        except ValueError:
            self.wake("control")
            return
        if self.ctrl.off_command(p):
            self.wake("control")

    def _timed(self, ht: HeadTarget | None, now_ns: int) -> None:
        """A GEO target that became followable now: marker frame -> here, in follow_latency."""
        if ht is not None and ht.stamp_ns:
            self.follow_lat_ms.append((now_ns - ht.stamp_ns) * 1e-6)

    # --- the control task ----------------------------------------------------------------------

    def task_control(self) -> None:
        self.resting = False
        js = self.latest("joint_state") if self.ros_neck is None else self.ros_neck.latest()
        if js is not None and js is not self.measured_js:  # a tick between two joint states: as measured
            self.measured_js = js
            try:
                p, v = neck_joints(js)
                self.ctrl.measure(p, v)
            except ValueError as e:
                self.reject("joint_state", str(e))
        with self.lock:
            if self.mode == "follow":
                self._follow(self.selector.pick(self.clock.now_ns()))
            now_ns = self.clock.now_ns()
            cmd = self.ctrl.tick((now_ns - self.t0_ns) * 1e-9, COMMAND_LEAD_S)
        if cmd is None:
            self.info["status"] = "waiting for joint_state"
            return
        command = JointCommand(
            stamp_ns=now_ns,
            names=list(JOINT_NAMES),
            position_rad=cmd.position_rad.tolist(),
            velocity_rad_s=cmd.velocity_rad_s.tolist(),
        )
        self.publish("joint_command", command)  # on a ROS 2 robot too: the evaluation and ps watch it
        if self.ros_neck is not None:
            self.ros_neck.command(command)
        self.ticks += 1
        self._report(now_ns, cmd.position_rad)

    def idle_control(self) -> float | None:
        """After a tick: wall s until the next one, an input earlier. ``HOLD_PERIOD_S`` when the
        neck has no work (no joint state yet, or the plan's goal was sent and no look_at waits
        on it), else ``MOVE_PERIOD_S``; None (a control period) while the guard limits or a
        re-plan waits (the plan then starts from the guard's state at once)."""
        with self.lock:
            ctrl = self.ctrl
            sent_s = None if ctrl.t_last is None else ctrl.t_last + COMMAND_LEAD_S
            t_s = (self.clock.now_ns() - self.t0_ns) * 1e-9 if sent_s is None else sent_s
            rest = ctrl.plan is None or (self.mode != "look_at" and ctrl.at_rest(t_s))
            self.resting = rest
            busy = ctrl.pending()
        if rest:
            return HOLD_PERIOD_S / self.clock.scale
        return None if busy else MOVE_PERIOD_S / self.clock.scale

    def _follow(self, pick: Pick | None) -> None:
        if pick is None or pick.key == self.target_key:
            return
        same = self._same_target(pick)
        self.target_key = pick.key
        if same:
            return  # the aimed point stays (``followed`` too: a slow drift adds up to a re-plan)
        self.followed = (pick.source, pick.name, pick.p_world)
        self.info["source"] = pick.source
        if pick.p_world is None:
            return  # no attentional object, or a behaviour that holds: keep looking where we look
        try:
            sol = self.ctrl.set_target(pick.p_world)
        except TargetRejected as e:
            self.reject("head_target" if pick.source == "geo" else "behaviour", str(e))
            return
        self.target_name = pick.name
        self._clamp_report(sol.clamped, sol.reason)

    def _clamp_report(self, clamped: bool, reason: str) -> None:
        if clamped != self.last_clamped:
            if clamped:
                self.log.warning("target %s unreachable: %s", self.target_name or "point", reason)
            self.last_clamped = clamped
        self.info["clamped"] = reason if clamped else "no"

    def _report(self, now_ns: int, commanded: np.ndarray) -> None:
        """The state's info at ``INFO_PERIOD_S``, rerun every ``rr_every`` control periods: by the
        clock, not by ticks (a resting task ticks ten times slower). Half a period of slack, so a
        tick a little early still counts."""
        every = self.log_every
        slack_ns = int(CONTROL_PERIOD_S * 0.5e9)
        logging_tick = self.rr is not None and every > 0 and now_ns >= self.next_log_ns and self.rr.is_enabled()
        info_tick = now_ns >= self.next_info_ns
        if not (info_tick or logging_tick):
            return  # the gaze error's kinematics cost a fifth of the 100 Hz tick: only when reported
        err = self._gaze_error_rad()
        meas = self.ctrl.measured_rad
        if info_tick:
            self.next_info_ns = now_ns + int(INFO_PERIOD_S * 1e9) - slack_ns
            self.info["mode"] = self.mode
            age_s = self.latest_age_s("head_target")
            following = self.mode == "follow" and math.isfinite(age_s) and age_s > HOLDING_AFTER_S
            self.info["status"] = f"holding: no head target for {age_s:.1f} s" if following else "running"
            self.info["gaze_error_deg"] = "-" if err is None else f"{math.degrees(err):.3f}"
            self.info["resyncs"] = str(self.ctrl.resyncs)
        if not logging_tick:
            return  # 10 Hz of the 100 Hz loop by default: rerun's cost stays off the control period
        self.next_log_ns = now_ns + int(every * CONTROL_PERIOD_S * 1e9) - slack_ns
        self.logs += 1
        self._stamped = False  # the recording's time is set by the first log of this tick
        goal, nan2 = self.ctrl.goal_rad, (math.nan, math.nan)
        row = (
            *(math.degrees(x) for x in commanded.tolist()),
            *(nan2 if meas is None else (math.degrees(x) for x in meas.tolist())),
            *(nan2 if goal is None else (math.degrees(x) for x in goal.tolist())),
            math.nan if err is None else math.degrees(err),
        )
        self._plot(row, now_ns)
        target = self.ctrl.target
        if target is not None and self._target_moved(target):
            self._stamp(now_ns)
            renamed = self.target_name != self.logged_name or self.logged_target is None
            # the styling is static (setup): a point's own fields cost a fifth of the whole archetype
            self.rr.log(
                "world/head_ctrl/target",
                rr.Points3D.from_fields(positions=[target], labels=[self.target_name or "target"] if renamed else None),
            )
            self.logged_target, self.logged_name = target, self.target_name
        if meas is not None and self.logs % GAZE_ARROW_EVERY_LOGS == 0 and self._arrow_moved(meas):
            self.arrow_meas = meas.copy()
            o, d = self.ctrl.aim_ray.ray(*meas.tolist())
            length = 1.0 if target is None else math.dist(target.tolist(), o)
            self._stamp(now_ns)
            self.rr.log("world/head_ctrl/gaze", rr.Arrows3D.from_fields(origins=[o], vectors=[[x * length for x in d]]))

    def _target_moved(self, target: np.ndarray) -> bool:
        """The target to draw again: another name, or a point ``RR_TARGET_STEP_M`` or more from the
        one drawn (a face's small re-plans in eye contact are not drawn each)."""
        last = self.logged_target
        if last is None or self.target_name != self.logged_name:
            return True
        return float(np.max(np.abs(target - last))) > RR_TARGET_STEP_M

    def _arrow_moved(self, meas: np.ndarray) -> bool:
        """The joints moved ``RR_STEP_DEG`` or more since the last gaze arrow (a still one stays drawn)."""
        last = self.arrow_meas
        return last is None or float(np.max(np.abs(np.degrees(meas - last)))) >= RR_STEP_DEG

    def _plot(self, row: tuple[float, ...], now_ns: int) -> None:
        if plot_news(self.plotted, row, now_ns):
            self.plotted = (now_ns, row)
            if self.scalars is not None:  # gathered as columns at their own stamp: no recording time to set
                self.scalars.add(RR_NECK_PATH, now_ns, row)
            else:
                self._stamp(now_ns)
                self.rr.log(RR_NECK_PATH, rr.Scalars(row))

    def _stamp(self, now_ns: int) -> None:
        """The recording's time of this logging tick, set once and only when something is logged
        (a resting neck's ticks log nothing)."""
        if not self._stamped:
            self.log_time(now_ns)
            self._stamped = True

    def _gaze_error_rad(self) -> float | None:
        """The controller's gaze error, computed again only when the measured joints or the target
        changed (a resting neck reports the same angle: its kinematics cost a fifth of a tick)."""
        meas, target = self.ctrl.measured_rad, self.ctrl.target
        key = None if meas is None or target is None else (*meas.tolist(), *target.tolist())
        if key is None or key != self._gaze_key:
            self._gaze_key, self._gaze_err = key, self.ctrl.gaze_error_rad()
        return self._gaze_err

    # --- services ------------------------------------------------------------------------------

    # (arguments arrive validated against interfaces/components.py: types, ranges, finite values)

    def act_look_at(self, activity, point: tuple[float, float, float], tolerance_deg: float | None, timeout_s: float):
        tol_deg = self.args.tolerance_deg if tolerance_deg is None else tolerance_deg
        with self.lock:
            try:  # reach and range depend on where the head is: checked here, not in the contract
                sol = self.ctrl.set_target(point)
            except TargetRejected as e:
                raise ServiceError(f"look_at: {e}") from None
            self.mode = "look_at"
            self.target_name = "look_at"
            self._clamp_report(sol.clamped, sol.reason)
            target = self.ctrl.target.copy()
        self.wake("control")
        t0 = self.clock.now_ns()
        tol = math.radians(tol_deg)
        while True:
            with self.lock:
                if self.mode != "look_at" or self.ctrl.target is None or np.any(self.ctrl.target != target):
                    if activity.interrupted.is_set():  # a new look_at interrupted this one
                        return self._result(sol, t0, interrupted=True) | {"superseded": True}
                    raise ServiceError("look_at superseded by another command (stop, follow)")
                if activity.interrupted.is_set():
                    self.ctrl.hold()
                    self.mode = "hold"
                    self.wake("control")
                    return self._result(sol, t0, interrupted=True)
                err = self.ctrl.gaze_error_rad()
                if err is not None:
                    activity.progress = f"gaze error {math.degrees(err):.2f} deg"
                if self.ctrl.settled(tol):
                    self.mode = "hold"  # stay on the point until follow or another look_at
                    return self._result(sol, t0, interrupted=False)
            if (self.clock.now_ns() - t0) * 1e-9 > timeout_s:
                raise ServiceError(
                    f"look_at not settled within {timeout_s:g} s (gaze error {math.degrees(err or math.nan):.2f} deg)"
                )
            activity.interrupted.wait(0.01)

    def _result(self, sol, t0_ns: int, interrupted: bool) -> dict:
        meas = self.ctrl.measured_rad
        err = self.ctrl.gaze_error_rad()
        return {
            "interrupted": interrupted,
            "clamped": sol.clamped,
            "reason": sol.reason,
            "error_deg": None if err is None else math.degrees(err),
            "pan_deg": None if meas is None else math.degrees(meas[0]),
            "tilt_deg": None if meas is None else math.degrees(meas[1]),
            "duration_s": (self.clock.now_ns() - t0_ns) * 1e-9,
        }

    def srv_stop(self) -> dict:
        with self.lock:
            self.ctrl.hold()
            self.mode = "hold"
            goal = self.ctrl.goal_rad
        self.wake("control")
        return {"mode": "hold", "goal_deg": None if goal is None else [math.degrees(x) for x in goal]}

    def srv_follow(self) -> dict:
        with self.lock:
            self.mode = "follow"
            self.target_key = None  # take the latest head target at the next tick
            self.followed = None
        self.wake("control")
        return {"mode": "follow"}

    def srv_follow_latency(self, reset: bool) -> dict:
        with self.lock:
            lat = np.array(self.follow_lat_ms)
            if reset:
                self.follow_lat_ms.clear()
        if lat.size == 0:
            return {"count": 0, "median_ms": None, "p95_ms": None}
        return {"count": int(lat.size), "median_ms": float(np.median(lat)), "p95_ms": float(np.percentile(lat, 95))}

    def srv_limits(self, value: dict | None) -> dict:
        with self.lock:
            if value is not None:
                try:
                    self.ctrl.set_limits(limits_from_value(self.ctrl.limits, value))
                except ValueError as e:
                    raise ServiceError(f"limits: {e}") from None
                self.wake("control")
            return limits_dict(self.ctrl.limits)
