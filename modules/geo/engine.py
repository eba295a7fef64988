"""GEO's cycle without I/O: inputs in (validated), one assessment per person, messages out.

``GeoEngine`` owns the world model, the one ``MentalRotation`` and each person's
``AttentionState``. The component shell feeds it the ports' messages and publishes what ``step``
returns; tests drive it directly.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

import numpy as np
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    ElementVisibility,
    HeadPose,
    HeadTarget,
    InteractionEvent,
    JointState,
    ObjectPoses,
    Visibility,
)
from shared_attention.modules.geo.attention import AttentionConfig, AttentionResult, AttentionState
from shared_attention.modules.geo.elements import ROBOT_TARGET, DegenerateMeshError, Element, build_elements
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import Assessment, assess
from shared_attention.modules.geo.social import SocialState, face_looked_at
from shared_attention.modules.geo.view import camera_view, eye_view
from shared_attention.modules.geo.view_reuse import ViewReuse
from shared_attention.modules.geo.world_model import GeoInputError, WorldModel
from shared_attention.scene.joints import neck_joints
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import T_from_pose


@dataclass
class PersonCycle:
    """What one person's assessment produced (for publishing and rerun)."""

    person: str
    assessment: Assessment | None
    result: AttentionResult | None
    attention: Attention
    visibility: Visibility | None
    head_target: HeadTarget | None
    events: list[AttentionEvent] = field(default_factory=list)
    robot_views: list[Assessment] = field(default_factory=list)


def visibility_msg(agent: str, a: Assessment, mu: float, cone_half_rad: float, stamp_ns: int) -> Visibility:
    return Visibility(
        stamp_ns=stamp_ns,
        agent=agent,
        mu=mu,
        elements=[
            ElementVisibility(
                element_id=e.element_id,
                name=e.name,
                kind=e.kind,
                pr_visible=e.pr_visible,
                pr_desired=e.pr_desired,
                pr_hidden=e.pr_hidden,
                watch=float(e.watch),
                visible=bool(e.watch >= mu),
                angle_rad=float(e.angle_rad),
                in_cone=bool(e.angle_rad <= cone_half_rad),
            )
            for e in a.elements
        ],
    )


#: The robot's camera views of the shared check are reused this long (of stamps: one frame of the
#: robot's 30 Hz) by the checks of other persons, whose cycles interleave (modules/geo/pose_slots.py).
ROBOT_VIEWS_REUSE_NS = 33_333_333


class GeoEngine:
    def __init__(
        self,
        knowledge: Knowledge,
        width: int = 320,
        height: int = 240,
        robot_width: int = 160,
        robot_height: int = 120,
        method: str = "fast",
        config: AttentionConfig | None = None,
        stale_s: float = 0.5,
    ):
        self.knowledge = knowledge
        self.mesh_errors: list[str] = []
        elements = _elements(knowledge, self.mesh_errors)
        self.world = WorldModel(knowledge, elements)
        self.mr = MentalRotation(elements, width, height)
        self.views = ViewReuse()  # a view's last render, while nothing in it moved by a pixel
        self.width, self.height = width, height
        self.robot_size = (robot_width, robot_height)
        self.method = method
        self.config = config or AttentionConfig(cone_deg=knowledge.persons[0].cone_deg)
        self.config.validate()
        self.stale_s = stale_s
        self.attention = {p.name: AttentionState(self.config) for p in knowledge.persons}
        self._head_msgs: dict[str, tuple[HeadPose, int]] = {}
        self._attended: dict[str, tuple[str, str]] = {}  # person -> (name, kind) of the latest decision
        self.rejected: Counter[str] = Counter()
        self.latest_visibility: dict[str, Visibility] = {}
        self._shared_cache: dict[int, int] = {}  # element_id -> stamp_ns of its last positive check
        # the robot's views, ((stamp_ns, pan, tilt), views): reused for ROBOT_VIEWS_REUSE_NS of stamps
        self._cycle_views: tuple[tuple, list[Assessment]] | None = None
        self._views_out: tuple | None = None  # the key of the views last handed to a PersonCycle
        self._T_view: tuple[tuple[float, float], np.ndarray] | None = None  # (neck_rad, T_world_view)
        self.social = SocialState()
        self._social_inputs: tuple | None = None  # what ``social`` was last updated with

    def T_world_view(self) -> np.ndarray:
        """The robot's cyclopean view at the current neck angles, kept with them: the relations
        and the shared check ask it each cycle, and the neck holds still most of the time."""
        kept = self._T_view
        if kept is None or kept[0] != self.world.neck_rad:
            T = self.knowledge.robot.T_world_view(*self.world.neck_rad)
            T.flags.writeable = False  # shared by every caller until the neck moves
            kept = self._T_view = (self.world.neck_rad, T)
        return kept[1]

    def target_kind(self, element_id: int) -> str:
        """The kind of an attention target (object, person, robot); "" for none."""
        e = self.world.elements.get(element_id) if element_id >= 0 else None
        return "" if e is None else e.kind

    # --- inputs: each raises GeoInputError (counted) and leaves the model as it was ------------

    def _reject(self, port: str, err: Exception) -> GeoInputError:
        self.rejected[port] += 1
        return err if isinstance(err, GeoInputError) else GeoInputError(str(err))

    def on_head_pose(self, msg: HeadPose, recv_ns: int) -> None:
        try:
            T = T_from_pose(msg.T_world_head.position_m, msg.T_world_head.quat_xyzw)
            if not np.all(np.isfinite(T)) or abs(np.linalg.norm(msg.T_world_head.quat_xyzw) - 1.0) > 0.01:
                raise GeoInputError(f"head pose of {msg.person!r}: quaternion is not a unit quaternion")
            posture = None
            if msg.hands:  # validated whole before anything changes: a refused message changes nothing
                wrists = {h.side: np.array(h.p_world_m) for h in msg.hands if h.quat_xyzw is None}
                hands = {h.side: _hand_T(h) for h in msg.hands if h.quat_xyzw is not None}
                posture = self.world.hands_posture(msg.person, wrists, hands)
            self.world.set_head(msg.person, T, msg.stamp_ns, msg.stale, msg.gaze_origin_m)
            if posture is not None:
                self.world.postures[msg.person] = posture
        except (GeoInputError, ValueError) as e:
            raise self._reject("head_pose", e) from None
        self._head_msgs[msg.person] = (msg, recv_ns)

    def on_objects(self, msg: ObjectPoses) -> list[str]:
        """Apply every valid object of the message; returns the errors of the refused ones."""
        if msg.clock_unsynced:  # stamps in an unknown time base: stale, the model keeps what it had
            self.rejected["objects_clock_unsynced"] += 1
            return []
        errors = []
        for o in msg.objects:
            try:
                T = T_from_pose(o.T_world_object.position_m, o.T_world_object.quat_xyzw)
                self.world.set_object(o.object_id, T, o.last_seen_ns, o.confidence)
            except (GeoInputError, ValueError) as e:
                errors.append(str(self._reject("objects", e)))
        return errors

    def on_joint_state(self, msg: JointState) -> None:
        if msg.clock_unsynced:  # stale (see on_objects)
            self.rejected["joint_state_clock_unsynced"] += 1
            return
        try:
            (pan_rad, tilt_rad), _ = neck_joints(msg)
            self.world.set_neck(pan_rad, tilt_rad, msg.stamp_ns)
        except (GeoInputError, ValueError) as e:
            raise self._reject("joint_state", e) from None

    # --- the cycle -----------------------------------------------------------------------------

    def decide(
        self,
        now_ns: int,
        masks: bool = False,
        persons: Collection[str] | None = None,
        decided: Callable[[PersonCycle], None] | None = None,
    ) -> list[PersonCycle]:
        """Assess each person of ``persons``, in that order (None: every person with a head pose),
        and decide their attention and head target; a stale one, named or not, keeps its attention (input_stale).
        The head target is final here, so that it can go out before ``share`` renders the robot's
        cameras: that check is off the marker-to-target path. ``decided`` is called with each
        person's cycle as soon as it is decided (its head target need not wait for the others')."""
        out = []
        rank = {name: i for i, name in enumerate(persons or ())}  # in the order given, then the rest
        for person in sorted(self.knowledge.persons, key=lambda p: rank.get(p.name, len(rank))):
            got = self._head_msgs.get(person.name)
            if got is None:
                continue
            msg, recv_ns = got
            state = self.attention[person.name]
            stale = msg.stale or msg.clock_unsynced or (now_ns - recv_ns) > self.stale_s * 1e9
            if not stale and persons is not None and person.name not in persons:
                continue  # not this person's cycle (modules/geo/pose_slots.py: cycles interleave)
            if stale:
                att = Attention(
                    stamp_ns=msg.stamp_ns,
                    person=person.name,
                    element_id=state.current,
                    name=state.current_name,
                    candidates=[],
                    input_stale=True,
                    target_kind=self.target_kind(state.current),
                )
                c = PersonCycle(person.name, None, None, att, None, None)
            else:
                c = self._assess_person(person, msg, masks)
            self._attended[c.person] = (c.attention.name, c.attention.target_kind)
            out.append(c)
            if decided is not None:
                decided(c)
        return out

    def _assess_person(self, person, msg: HeadPose, masks: bool) -> PersonCycle:
        stamp = msg.stamp_ns
        T_head = self.world.heads[person.name].T_world_head
        p_head_eyes = self.world.p_head_eyes(person.name)  # the mocap client's: one source of the eyes
        view = eye_view(person.name, T_head, p_head_eyes, person.fov_deg, self.width, self.height)
        viewer = self.world.person_ids[person.name]
        c = self.config
        state = self.attention[person.name]
        cone_rad = c.cone_half_rad + c.cone_margin_rad  # what the decision reads (attention.py)
        a = self.views.assess(self.world, self.mr, view, viewer, self.method, masks, cone_rad, state.current)
        res = state.update(stamp, a.elements)
        vis = visibility_msg(person.name, a, c.mu, c.cone_half_rad, stamp)
        self.latest_visibility[person.name] = vis
        events = [
            AttentionEvent(
                stamp_ns=ev.stamp_ns,
                person=person.name,
                kind=ev.kind,
                element_id=ev.element_id,
                name=ev.name,
                target_kind=self.target_kind(ev.element_id),
            )
            for ev in res.events
        ]
        kind = self.target_kind(res.element_id)
        if res.element_id >= 0 and kind != "robot":  # the robot cannot look at its own head
            p = self.world.cog_world(res.element_id)
            target = HeadTarget(
                stamp_ns=stamp,
                person=person.name,
                element_id=res.element_id,
                name=res.name,
                p_world=(float(p[0]), float(p[1]), float(p[2])),
            )
        else:  # nothing attended, or the robot: no point to look at (the robot's name says which)
            robot = kind == "robot"
            target = HeadTarget(
                stamp_ns=stamp,
                person=person.name,
                element_id=res.element_id if robot else -1,
                name=res.name if robot else "",
                p_world=(0.0, 0.0, 0.0),
                valid=False,
            )
        att = Attention(
            stamp_ns=stamp,
            person=person.name,
            element_id=res.element_id,
            name=res.name,
            candidates=list(res.candidates),
            target_kind=kind,
        )
        return PersonCycle(person.name, a, res, att, vis, target, events)

    def interactions(self, cycles: list[PersonCycle], stamp_ns: int) -> list[InteractionEvent]:
        """The cycle's social events: mutual gaze, people gazing at each other, joint attention; of
        every person's latest decision, this cycle's or an earlier one's."""
        attended = {**self._attended, **{c.person: (c.attention.name, c.attention.target_kind) for c in cycles}}
        looks_at = ""  # whose face the robot looks at matters only to a person who attends the robot
        if any(kind == "robot" for _, kind in attended.values()):
            faces = {}
            for p in self.knowledge.persons:
                h = self.world.heads.get(p.name)
                if h is not None:
                    faces[p.name] = self.world.cog_world(self.world.person_ids[p.name])
            looks_at = face_looked_at(self.T_world_view(), faces, self.config.cone_half_rad)
        inputs = (tuple(sorted(attended.items())), looks_at)
        if inputs == self._social_inputs:
            return []  # the relations are a function of these: the same ones hold, none starts or ends
        self._social_inputs = inputs
        return [
            InteractionEvent(
                stamp_ns=ev.stamp_ns,
                relation=ev.relation.relation,
                kind=ev.kind,
                persons=list(ev.relation.persons),
                target=ev.relation.target,
                since_ns=ev.since_ns,
            )
            for ev in self.social.update(stamp_ns, attended, looks_at)
        ]

    def share(self, c: PersonCycle) -> None:
        """Complete ``c.attention.shared``: does the robot attend to the person's object too?"""
        if c.result is None or c.attention.element_id < 0:
            return
        c.attention.shared, c.robot_views = self._shared(c.attention.element_id, c.attention.stamp_ns)

    #: The shared-attention check renders the robot's two cameras; once shared, the robot's head
    #: holds still next to GEO's 30 Hz, so a positive result is reused this long (system time).
    SHARED_REFRESH_NS = 200_000_000

    def _shared(self, element_id: int, stamp_ns: int) -> tuple[bool, list[Assessment]]:
        """The robot looks at the element (within the attentional cone of its cyclopean view) and
        sees it with Watch >= mu from each of its cameras (refreshed every SHARED_REFRESH_NS)."""
        since = self._shared_cache.get(element_id)
        if since is not None and 0 <= stamp_ns - since < self.SHARED_REFRESH_NS:
            return True, []
        ok, views = self._shared_now(element_id, stamp_ns)
        # only a positive answer is reused: while the head still turns, ask again next cycle
        if ok:
            self._shared_cache[element_id] = stamp_ns
        else:
            self._shared_cache.pop(element_id, None)
        key = self._cycle_views[0] if self._cycle_views is not None and views else None
        if key is None or key == self._views_out:
            return ok, []  # the views go out once: with the first person whose check rendered them
        self._views_out = key
        return ok, views

    def _shared_now(self, element_id: int, stamp_ns: int) -> tuple[bool, list[Assessment]]:
        robot = self.knowledge.robot
        pan, tilt = self.world.neck_rad
        T_view = self.T_world_view()
        d = self.world.cog_world(element_id) - T_view[:3, 3]
        angle = float(np.arccos(np.clip(T_view[:3, 2] @ d / max(np.linalg.norm(d), 1e-9), -1, 1)))
        if angle > self.config.cone_half_rad:
            return False, []  # the robot looks elsewhere: no need to render its cameras (several persons)
        last = self._cycle_views
        if last is not None and last[0][1:] == (pan, tilt) and 0 <= stamp_ns - last[0][0] < ROBOT_VIEWS_REUSE_NS:
            views = last[1]  # rendered for another person's check within the same robot frame
        else:  # the cameras render at most once a robot frame, whichever persons' elements they check
            views = []
            robot_id = self.world.element("robot", ROBOT_TARGET).element_id
            for name in robot.cameras:
                v = self._robot_view(name, pan, tilt)
                a = self.views.assess(self.world, self.mr, v, robot_id, self.method)
                views.append(a)
                self.latest_visibility[v.name] = visibility_msg(
                    v.name, a, self.config.mu, self.config.cone_half_rad, stamp_ns
                )
            self._cycle_views = ((stamp_ns, pan, tilt), views)
        ok = True
        for a in views:
            e = a.get(element_id)
            ok = ok and e is not None and e.watch >= self.config.mu
        return ok, views

    def _robot_view(self, camera: str, pan_rad: float, tilt_rad: float):
        """One of the robot's cameras at the neck angles, rendered at GEO's robot resolution."""
        robot = self.knowledge.robot
        cam = robot.cameras[camera]
        return camera_view(
            f"{robot.name}/{camera}",
            cam.K,
            cam.width,
            cam.height,
            robot.T_world_camera(camera, pan_rad, tilt_rad),
            *self.robot_size,
        )

    def warm_up(self) -> None:
        """One person view and one robot camera view rendered from the nominal poses, so that the
        first real cycle does not pay for shader compilation and mesh upload (a restarted GEO is
        then ready when it says it is alive). Changes no state."""
        person = self.knowledge.persons[0]
        T_head = person.T_world_seat.copy()
        T_head[:3, 3] = person.T_world_seat[:3, :3] @ person.p_seat_head + person.T_world_seat[:3, 3]
        view = eye_view(person.name, T_head, person.p_head_eyes, person.fov_deg, self.width, self.height)
        assess(self.world, self.mr, view, self.world.person_ids[person.name], self.method)
        robot = self.knowledge.robot
        v = self._robot_view(next(iter(robot.cameras)), *self.world.neck_rad)
        assess(self.world, self.mr, v, self.world.element("robot", ROBOT_TARGET).element_id, self.method)

    def set_fixed(self, names: list[str]) -> list[str]:
        """Mark these elements (obstacles or objects, by name) fixed: they occlude, never attract."""
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise GeoInputError(f"fixed obstacles: expected a list of names, got {names!r}")
        known = {e.name: e for e in self.world.elements.values() if e.kind in ("obstacle", "object")}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise GeoInputError(f"fixed obstacles: unknown element(s) {unknown} (known: {sorted(known)})")
        for e in known.values():
            e.fixed = e.name in names
        return self.fixed_names()

    def fixed_names(self) -> list[str]:
        """The fixed obstacles and objects, as ``set_fixed`` takes them (persons and the robot are
        always targets, never settable: the attribute reads what it set)."""
        return sorted(e.name for e in self.world.elements.values() if e.fixed and e.kind in ("obstacle", "object"))


def _elements(knowledge: Knowledge, errors: list[str]) -> list[Element]:
    """Every element; one with a degenerate mesh is left out and its error recorded."""
    try:
        return build_elements(knowledge)
    except DegenerateMeshError:
        pass
    out = []
    for o in knowledge.objects:
        try:
            out += [
                e
                for e in build_elements(dataclasses.replace(knowledge, objects=(o,), obstacles=()))
                if e.kind == "object"
            ]
        except DegenerateMeshError as e:
            errors.append(str(e))
    for i, ob in enumerate(knowledge.obstacles):
        try:
            els = build_elements(dataclasses.replace(knowledge, objects=(), obstacles=(ob,)))
            for e in els:
                if e.kind == "obstacle":
                    e.element_id += i
                    out.append(e)
        except DegenerateMeshError as e:
            errors.append(str(e))
    try:
        out += [
            e
            for e in build_elements(dataclasses.replace(knowledge, objects=(), obstacles=()))
            if e.kind in ("person", "robot")
        ]
    except DegenerateMeshError as e:
        errors.append(str(e))
    return sorted(out, key=lambda e: e.element_id)


def _hand_T(h) -> np.ndarray:
    """A hand cluster's pose from ``HandPosition`` (unit quaternion checked)."""
    if abs(float(np.linalg.norm(h.quat_xyzw)) - 1.0) > 0.01:
        raise GeoInputError(f"hands: {h.side} hand quaternion {list(h.quat_xyzw)} is not a unit quaternion")
    return T_from_pose(h.p_world_m, h.quat_xyzw)
