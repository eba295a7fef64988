"""The attention_behaviour component: wires the ``Arbiter`` codel to ports, services and rerun.

It arbitrates and does not relay. In ports: ``attended`` (GEO's head target per person: their
attentional object and point), ``head_pose`` (the persons' eyes, for eye contact: a pull port,
drained when arbitrating: a face counts from its read, at most a heartbeat after it came) and
``joint_state`` (is the head on the point yet). The faces come from mocap_client's ``faces``
port (its head poses every 0.1 s): the task takes one at most that often, and every message a port
receives costs Zenoh's threads a wake-up, pull port or not. Out port ``behaviour`` (``BehaviourState``) is
head_ctrl's selector (modules/head_ctrl/selector.py): under ``follow`` head_ctrl takes GEO's head
target of the followed person straight from GEO, so the follow path has no hop more than without
this component; under ``eye_contact``, ``direct`` and ``rest`` the state carries the point to look
at. A GEO message that names another target than the person's last one (or comes after it went
stale) is arbitrated in the port's callback, and a switch published at once; one on the same
target can change no decision, and only the newest of each person is kept for the next
arbitration (its point, stamp and arrival: ``_take_pending``). The ``arbitrate`` task (30 Hz)
runs the behaviours' timers (direct's eye contact then object, stale inputs, eye contact as the
face moves) and publishes the state when it changes (a switch, a point that moves by
``POINT_STEP_M`` or more) and every ``HEARTBEAT_S`` (head_ctrl's selector stays fresh). Under
follow and rest, with nobody attending the robot, nothing changes between inputs but an input
going stale: the task then rests until that moment or the heartbeat, whichever comes first, and
a GEO message on a new target is arbitrated in its callback anyway. Every switch is logged,
published and kept. ``direct_attention`` asks GEO's ``visible_to`` first, then runs the referential gaze."""

from __future__ import annotations

import json
import math
import threading
from collections import deque

import numpy as np
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces import keys
from shared_attention.interfaces.components import ATTENTION_BEHAVIOUR
from shared_attention.interfaces.messages import BehaviourState, HeadPose, HeadTarget
from shared_attention.modules.attention_behaviour.arbiter import (
    ROBOT_TARGET,
    Arbiter,
    Decision,
    FollowPolicy,
    PolicyError,
    Switch,
)
from shared_attention.runtime.component import ComponentShell, ServiceError
from shared_attention.scene.joints import neck_joints

#: How long to wait for GEO's visible_to answer (its placement search renders up to ~120 views).
VISIBLE_TO_TIMEOUT_S = 10.0
#: The head is on a point when its view axis passes this close to it (deg).
ON_TARGET_DEG = 3.0
#: A point (eye contact's face) that moved less than this since the state last published (m) is
#: no change: a face's mocap noise is ~0.5 mm a step, and head_ctrl re-plans only beyond its
#: dead-band of 0.1 deg (2.6 mm at 1.5 m). The heartbeat carries the newest point anyway.
POINT_STEP_M = 1e-3
#: An unchanged state goes out at least this often: head_ctrl's selector holds one for 0.5 s
#: (modules/head_ctrl/selector.py), five heartbeats.
HEARTBEAT_S = 0.1
#: In eye contact the task takes the face this often (s), not at its 30 Hz: a face sways a few mm a
#: second, within head_ctrl's follow dead-band (0.1 deg, 2.6 mm at 1.5 m) over such a period, and a
#: switch to or from eye contact is decided in the attended port's callback anyway.
FACE_PERIOD_S = HEARTBEAT_S


class AttentionBehaviour(ComponentShell):
    declaration = ATTENTION_BEHAVIOUR

    def setup(self) -> None:
        a = self.args
        self.persons = tuple(p.name for p in self.knowledge.persons)
        try:
            policy = FollowPolicy.parse(a.follow, self.persons)
        except PolicyError as e:
            raise SystemExit(f"attention_behaviour: --follow: {e}") from None
        self.lock = threading.Lock()
        self.arbiter = Arbiter(policy, a.rest_point, a.stale_s)
        self.switches: deque[dict] = deque(maxlen=50)
        self.reached: dict[str, tuple[str, int]] = {}  # person -> (attended name, recv_ns): direct's goal
        self.pending: dict[str, tuple] = {}  # person -> newest unchanged attention (Arbiter.observe's arguments)
        self.cycles = 0
        self._sent: tuple | None = None  # the fields of the last state published
        self._sent_p: tuple[float, float, float] = (0.0, 0.0, 0.0)  # and its point
        self._sent_ns = 0  # its wall time (clock.now_ns)
        self.info["follow"] = str(policy)

    # --- in ports ----------------------------------------------------------------------------------

    def on_attended(self, msg: HeadTarget) -> None:
        now = self.clock.now_ns()
        # the robot as the target comes without a point (GEO's head target is not valid then)
        name = msg.name if msg.valid or msg.name == ROBOT_TARGET else ""
        seen = (msg.person, name, msg.p_world if msg.valid else None, msg.stamp_ns, now)
        with self.lock:
            if msg.valid:
                self.reached[msg.person] = (msg.name, now)
            if self._unchanged(msg.person, name, now):
                # the same target, still fresh: nothing to decide (the arbitration takes the newest)
                self.pending[msg.person] = seen
                return
            self._take_pending()
            self._take_faces(now)
            self.arbiter.observe(*seen)
            self._step(now)  # a switch goes out at once; under follow, head_ctrl has GEO's target
            moving = self.arbiter.next_change_ns(now) is None
        if moving:
            self.wake("arbitrate")  # a face to follow (eye contact): the task's cycles, not its rest

    def _unchanged(self, person: str, name: str, now_ns: int) -> bool:
        """Whether a person's attention on ``name`` changes no decision: the person's last one named
        the same target and is still fresh (under the lock). Then only its point, stamp and time of
        arrival are news: the newest is kept for the next arbitration (``_take_pending``)."""
        o = self.arbiter.observed.get(person)
        if o is None or o.name != name:
            return False
        last = self.pending.get(person)
        recv_ns = last[4] if last is not None else o.recv_ns
        return now_ns - recv_ns <= self.arbiter.stale_s * 1e9

    def _take_pending(self) -> None:
        """The newest unchanged attention of each person into the arbiter (under the lock)."""
        if self.pending:
            for seen in self.pending.values():
                self.arbiter.observe(*seen)
            self.pending.clear()

    def _take_faces(self, now_ns: int) -> None:
        """The faces that came since the last arbitration (a pull port: no callback for each of
        the 120 a second and person), the newest of each person kept (the caller holds ``lock``)."""
        msg: HeadPose
        for msg in self.drain("head_pose"):
            if not msg.stale:
                self.arbiter.face(msg.person, msg.gaze_origin_m, now_ns)

    # --- arbitration ---------------------------------------------------------------------------

    def _step(self, now_ns: int) -> Decision:
        self._take_pending()
        d, sw = self.arbiter.step(now_ns)
        if sw is not None:
            self._switched(d, sw)
        return d

    def _state(self, d: Decision, switched: bool) -> BehaviourState:
        """The selector: under follow, no point (head_ctrl takes GEO's target of ``person``)."""
        aim = d.behaviour != "follow" and d.p_world is not None
        return BehaviourState(
            stamp_ns=d.stamp_ns,
            behaviour=d.behaviour,
            reason=d.reason,
            person=d.person,
            target=d.target,
            p_world=d.p_world if aim else (0.0, 0.0, 0.0),
            aim=aim,
            phase=d.phase,
            policy=str(self.arbiter.policy),
            switched=switched,
        )

    def _switched(self, d: Decision, sw: Switch) -> None:
        self.log.info("behaviour %s -> %s%s: %s", sw.old or "-", sw.new, f" ({d.phase})" if d.phase else "", sw.reason)
        self.switches.append({"t_ns": sw.t_ns, "from": sw.old, "to": sw.new, "phase": d.phase, "reason": sw.reason})
        self.info["behaviour"] = d.behaviour + (f"/{d.phase}" if d.phase else "")
        self._send(self._state(d, True), self.clock.now_ns())
        self._log_rerun(d, sw)

    def _send(self, st: BehaviourState, now_ns: int) -> None:
        self.publish("behaviour", st)
        self._sent, self._sent_p, self._sent_ns = _fields(st), tuple(st.p_world), now_ns

    def _on_target(self, d: Decision | None) -> bool:
        """Is the head's view axis (measured joints) on the decision's point?"""
        js = self.latest("joint_state")
        if js is None or d is None or d.p_world is None:
            return False
        try:
            (pan, tilt), _ = neck_joints(js)
        except ValueError as e:
            self.reject("joint_state", str(e))
            return False
        T = self.knowledge.robot.T_world_view(pan, tilt)
        v = np.asarray(d.p_world) - T[:3, 3]
        c = float(T[:3, 2] @ v / max(float(np.linalg.norm(v)), 1e-9))
        return math.degrees(math.acos(max(-1.0, min(1.0, c)))) <= ON_TARGET_DEG

    def task_arbitrate(self) -> None:
        now = self.clock.now_ns()
        with self.lock:
            self._take_faces(now)
            cur = self.arbiter.current
            if cur is not None and cur.behaviour == "direct":
                self.arbiter.on_target(now, self._on_target(cur))
            d = self._step(now)
            self.cycles += 1
            st = self._state(d, False)
            if self._changed(st) or now - self._sent_ns >= HEARTBEAT_S * 1e9:
                self._send(st, now)

    def _changed(self, st: BehaviourState) -> bool:
        """Whether the state differs from the last one published: any field head_ctrl's selector
        reads, or the point moved by ``POINT_STEP_M`` or more."""
        return _fields(st) != self._sent or math.dist(st.p_world, self._sent_p) >= POINT_STEP_M

    def idle_arbitrate(self) -> float | None:
        """How long (wall s) the task may rest: until the heartbeat or the next input goes stale,
        under follow or rest with nobody attending the robot; until the heartbeat in eye contact
        (or while a person attending the robot waits for their face): the face is taken at the
        heartbeat's pace (``FACE_PERIOD_S``); None (a cycle a period) while directing attention."""
        now = self.clock.now_ns()
        with self.lock:
            self._take_pending()
            change_ns = self.arbiter.next_change_ns(now)
            cur = self.arbiter.current
            directing = self.arbiter.direct is not None or (cur is not None and cur.behaviour == "direct")
        if change_ns is None:
            if directing:
                return None  # its phases' timers and the head's arrival on the face, the object
            change_ns = now + int(FACE_PERIOD_S * 1e9)
        wake_ns = min(change_ns, self._sent_ns + int(HEARTBEAT_S * 1e9))
        return max(0.0, (wake_ns - now) * 1e-9 / self.clock.scale)

    # --- services ----------------------------------------------------------------------------------

    def srv_follow(self, value: str | None):
        if value is not None:
            try:
                policy = FollowPolicy.parse(value, self.persons)
            except PolicyError as e:
                raise ServiceError(str(e)) from None
            with self.lock:
                self.arbiter.policy = policy
            self.info["follow"] = str(policy)
            self.wake("arbitrate")
        return str(self.arbiter.policy)

    def srv_behaviour(self) -> dict:
        with self.lock:
            d = self.arbiter.current
            return {
                "behaviour": d.behaviour if d else "",
                "reason": d.reason if d else "",
                "phase": d.phase if d else "",
                "target": d.target if d else "",
                "policy": str(self.arbiter.policy),
                "switches": list(self.switches)[-10:],
            }

    def _visible_to(self, person: str, obj: str, reach_m: float) -> dict:
        payload = json.dumps({"person": person, "object": obj, "reach_m": reach_m}).encode()
        replies = list(
            self.session.get(keys.service_key("geo", "visible_to"), payload=payload, timeout=VISIBLE_TO_TIMEOUT_S)
        )
        for r in replies:
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())["result"]
            err = json.loads(r.err.payload.to_bytes())
            raise ServiceError(f"geo visible_to: {err.get('message', err)}", "failed")
        raise ServiceError(f"geo visible_to: no reply within {VISIBLE_TO_TIMEOUT_S:g} s", "unavailable")

    def act_direct_attention(self, activity, person: str, object: str, timeout_s: float, reach_m: float) -> dict:
        if person not in self.persons:
            raise ServiceError(f"direct_attention: unknown person {person!r} (known: {', '.join(self.persons)})")
        t0 = self.clock.now_ns()
        seen = self._visible_to(person, object, reach_m)
        base = {"person": person, "object": object, "watch": seen["watch"], "suggestion": seen["suggestion"]}
        if not seen["visible"]:
            self.log.info("direct_attention %s->%s refused: %s", person, object, seen["reason"])
            self._log_suggestion(object, seen.get("suggestion"))
            return base | {
                "outcome": "not_visible",
                "reason": seen["reason"],
                "hidden_by": seen["hidden_by"],
                "time_to_joint_attention_s": None,
            }
        activity.progress = "eye contact"
        with self.lock:
            self.arbiter.start_direct(person, object, seen["p_object"], t0, self.args.eye_contact_s)
            self._step(t0)
        self.wake("arbitrate")
        try:
            while True:
                now = self.clock.now_ns()
                with self.lock:
                    got = self.reached.get(person)
                    d = self.arbiter.current
                if d is not None and d.phase == "object":
                    activity.progress = f"looking at {object}"
                if got is not None and got[0] == object and got[1] >= t0:
                    with self.lock:
                        dr = self.arbiter.direct
                        on_obj = dr.on_object_ns if dr is not None else None
                    # from the moment the robot's gaze is on the object (the request's start if never)
                    t_ja = (got[1] - (on_obj if on_obj is not None and on_obj <= got[1] else t0)) * 1e-9
                    total = (got[1] - t0) * 1e-9
                    self.log.info(
                        "direct_attention %s->%s: joint attention %.2f s after the look (%.2f s in all)",
                        person,
                        object,
                        t_ja,
                        total,
                    )
                    return base | {
                        "outcome": "succeeded",
                        "reason": "",
                        "time_to_joint_attention_s": t_ja,
                        "total_s": total,
                        "gaze_on_object": on_obj is not None,
                    }
                if activity.interrupted.is_set():
                    return base | {"outcome": "interrupted", "reason": "interrupted", "time_to_joint_attention_s": None}
                if (now - t0) * 1e-9 > timeout_s:
                    self.log.info("direct_attention %s->%s: timeout after %g s", person, object, timeout_s)
                    return base | {
                        "outcome": "timeout",
                        "reason": f"no attention on {object} within {timeout_s:g} s",
                        "time_to_joint_attention_s": None,
                    }
                activity.interrupted.wait(0.01)
        finally:
            with self.lock:
                self.arbiter.end_direct()
                self._step(self.clock.now_ns())

    # --- rerun ------------------------------------------------------------------------------------

    def _log_suggestion(self, obj: str, suggestion: dict | None) -> None:
        """The suggested placement as a ring on the table (rerun)."""
        if self.rr is None or not suggestion or suggestion.get("p_world") is None:
            return
        try:
            p = np.asarray(suggestion["p_world"])
            ring = [p + 0.05 * np.array([math.cos(a), math.sin(a), 0.0]) for a in np.linspace(0, 2 * math.pi, 33)]
            self.log_time(self.clock.now_ns())
            self.rr.log(
                "world/attention_behaviour/suggested_spot",
                rr.LineStrips3D([ring], colors=[[0, 220, 0]], labels=[f"{obj} here"]),
            )
        except Exception as e:  # rerun must never stop the behaviour
            self.log.warning("rerun logging failed: %s", e)

    def _log_rerun(self, d: Decision, sw: Switch) -> None:
        if self.rr is None:
            return
        try:
            self.log_time(sw.t_ns)
            phase = f" ({d.phase})" if d.phase else ""
            self.rr.log("attention_behaviour/switches", rr.TextLog(f"{sw.old or '-'} -> {sw.new}{phase}: {sw.reason}"))
            self.rr.log(
                "attention_behaviour/behaviour",
                rr.Scalars(float(("rest", "follow", "eye_contact", "direct").index(d.behaviour))),
            )
            if d.behaviour == "direct" and d.p_world is not None:
                js = self.latest("joint_state")
                pan, tilt = neck_joints(js)[0] if js is not None else (0.0, 0.0)
                p_eyes = self.knowledge.robot.T_world_view(pan, tilt)[:3, 3]
                self.rr.log(
                    "world/attention_behaviour/referential_gaze",
                    rr.LineStrips3D([[p_eyes, d.p_world]], colors=[[255, 160, 0]], labels=[d.target]),
                )
        except Exception as e:  # rerun must never stop the behaviour
            self.log.warning("rerun logging failed: %s", e)


def _fields(st: BehaviourState) -> tuple:
    """What head_ctrl's selector reads of a state but its point: a change of any is news."""
    return (st.behaviour, st.reason, st.person, st.target, st.aim, st.phase, st.policy)
