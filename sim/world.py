"""The ``world`` part of a scenario file: what the world does (the simulator only reads it).

``knowledge`` (parsed by scene/scenario.py) is what the robot knows; ``world`` is the truth that
the simulator plays: the true object poses, the robot's initial neck angles, which persons act,
and a timeline of gaze shifts, hand movements and object movements. Each gaze and hand entry
belongs to one person (``person:``, default the scenario's ``person``); every person named by an
entry, by ``rest`` or by ``persons`` acts on a timeline of their own, the others sit still. The format is documented in
docs/SCENARIOS.md. Errors name the file, line and key, as scene/scenario.py does.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from shared_attention.scene.scenario import Knowledge, parse_knowledge, resolve
from shared_attention.scene.transforms import make_T, rot_z
from shared_attention.scene.yamlread import Node, ScenarioError, load_yaml, parse_yaml

HANDS = ("left", "right")
TIMELINE_KINDS = ("look_at", "hand", "move", "request")
#: What a robot request in the timeline may ask (attention_behaviour's activities).
REQUEST_KINDS = ("direct_attention",)
REQUEST_OUTCOMES = ("succeeded", "not_visible", "timeout")


@dataclass(frozen=True)
class Gaze:
    """Look at ``target`` from ``at_s`` (the shift starts then) and hold it ``hold_s`` after the shift.

    ``target`` is an object name, a person's name (their head), ``"robot"`` (the robot's head) or
    a world point (3 floats); ``offset_deg`` (yaw left, pitch down) turns the gaze from it, for
    near misses and ties. ``expect`` is the attended element the author expects during the hold
    once the dwell has passed ("" = none), or None.
    """

    index: int
    at_s: float
    target: str | tuple[float, float, float]
    hold_s: float
    shift_s: float | None = None
    expect: str | None = None
    offset_deg: tuple[float, float] = (0.0, 0.0)
    person: str = ""  # whose gaze ("" = the scenario's acting person)

    @property
    def target_name(self) -> str:
        return self.target if isinstance(self.target, str) else "point"


@dataclass(frozen=True)
class HandMove:
    """Move a hand to ``to_seat_m`` (seat frame) over ``duration_s`` (minimum jerk) from ``at_s``."""

    index: int
    at_s: float
    hand: str
    to_seat_m: np.ndarray
    duration_s: float
    person: str = ""  # whose hand ("" = the scenario's acting person)


@dataclass(frozen=True)
class ObjectMove:
    """Move an object to a new pose over ``duration_s`` (minimum jerk; 0 = at once) from ``at_s``."""

    index: int
    at_s: float
    name: str
    T_world_object: np.ndarray
    duration_s: float


@dataclass(frozen=True)
class Request:
    """A robot request the evaluation makes at ``at_s``: ``direct_attention(person, object,
    timeout_s)`` of attention_behaviour; ``expect`` is the outcome the author expects (or None),
    ``hidden_by`` the occluder expected when the outcome is not_visible."""

    index: int
    at_s: float
    kind: str
    person: str
    object: str
    timeout_s: float
    expect: str | None = None
    hidden_by: str | None = None

    def args(self) -> dict:
        return {"person": self.person, "object": self.object, "timeout_s": self.timeout_s}


@dataclass(frozen=True)
class RespondsToGaze:
    """The acting person follows the robot's referential gaze (eye contact, then an object) with
    ``probability``, after a latency drawn in ``latency_s``, when the object is visible to them;
    they then hold it ``hold_s``. Otherwise (``otherwise``) they keep their script or look back at
    the robot."""

    probability: float = 1.0
    latency_s: tuple[float, float] = (0.4, 1.2)
    hold_s: float = 3.0
    otherwise: str = "script"  # or "robot"


@dataclass(frozen=True)
class HeadMotion:
    """Human-like head motion: minimum-jerk shifts and a small fixational jitter and sway."""

    shift_s: tuple[float, float] = (0.3, 0.6)  # for small and for large (>= 60 deg) shifts
    jitter_deg: float = 0.3  # RMS of the head's angular jitter while fixating
    sway_mm: float = 1.5  # RMS of the head centre's translation


@dataclass(frozen=True)
class ExpectWindow:
    """The author's statement: ``person`` attends ``attended`` ("" = none) from ``from_s`` to ``to_s``."""

    person: str
    from_s: float
    to_s: float
    attended: str


@dataclass(frozen=True)
class TruthSettings:
    mu: float = 0.5  # an element is visible when at least this fraction of it is
    width: int = 320  # the truth's eye camera (GEO's resolution or finer)
    height: int = 240
    dwell_s: float = 0.4  # GEO's documented dwell


@dataclass(frozen=True)
class World:
    seed: int
    duration_s: float
    pan_rad: float
    tilt_rad: float
    T_world_objects: dict[str, np.ndarray]
    person: str
    rest: str | tuple[float, float, float]
    head_motion: HeadMotion
    truth: TruthSettings
    gazes: tuple[Gaze, ...] = ()
    hand_moves: tuple[HandMove, ...] = ()
    object_moves: tuple[ObjectMove, ...] = ()
    expect: tuple[ExpectWindow, ...] = ()
    requests: tuple[Request, ...] = ()
    responds_to_gaze: RespondsToGaze | None = None
    #: the persons who act (``person`` first, then in the knowledge's order); the others sit still
    acting: tuple[str, ...] = ()
    #: a person's own rest target, where it differs from ``rest``
    rests: dict[str, str | tuple[float, float, float]] = field(default_factory=dict)

    @property
    def actors(self) -> tuple[str, ...]:
        return self.acting or (self.person,)

    def rest_of(self, person: str) -> str | tuple[float, float, float]:
        """Where ``person`` looks between gaze entries (the shared ``rest``, or the robot for the
        person that ``rest`` names)."""
        r = self.rests.get(person, self.rest)
        return "robot" if r == person else r

    def gazes_of(self, person: str) -> tuple[Gaze, ...]:
        return tuple(g for g in self.gazes if (g.person or self.person) == person)

    def hand_moves_of(self, person: str) -> tuple[HandMove, ...]:
        return tuple(h for h in self.hand_moves if (h.person or self.person) == person)


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    file: str
    knowledge: Knowledge
    world: World
    extra: dict = field(default_factory=dict)


def load_scenario(scenario: str | Path) -> Scenario:
    """A built-in scenario name or a YAML path -> knowledge and world, both validated."""
    path = resolve(scenario)
    return _scenario(load_yaml(path), str(path))


def parse_scenario(text: str, file: str = "<string>") -> Scenario:
    return _scenario(parse_yaml(text, file), file)


def _scenario(root: Node, file: str) -> Scenario:
    root.check_keys({"name", "description", "knowledge", "world", "expect"})
    knowledge = parse_knowledge(root)
    world = parse_world(root, knowledge)
    if root.has("expect"):
        world = replace(world, expect=parse_expect(root, knowledge, world))
    return Scenario(knowledge.name, root.str("description", ""), file, knowledge, world)


def _T_pose(n: Node) -> np.ndarray:
    return make_T(rot_z(np.radians(n.num("yaw_deg", 0.0))), np.array(n.vec("position", 3)))


def _target(n: Node, key: str, knowledge: Knowledge, actor: str | None = None) -> str | tuple[float, float, float]:
    node = n.child(key)
    if isinstance(node.value, list):
        p = n.vec(key, 3)
        return (p[0], p[1], p[2])
    names = [o.name for o in knowledge.objects] + [p.name for p in knowledge.persons if p.name != actor]
    if node.value == "robot" or node.value in names:
        return node.value
    raise node.error(
        f"{node.value!r} is not an object or another person ({', '.join(names)}), 'robot' or a point [x, y, z]"
    )


def _attended(n: Node, key: str, knowledge: Knowledge) -> str:
    """An element that can hold attention (an object, a person, the robot) or none (returned as "")."""
    value = n.str(key)
    names = [o.name for o in knowledge.objects] + [p.name for p in knowledge.persons] + ["robot"]
    if value not in (*names, "none"):
        raise n.error(f"{value!r} is not an object, a person or the robot ({', '.join(names)}) or none", key)
    return "" if value == "none" else value


def parse_expect(root: Node, knowledge: Knowledge, world: World) -> tuple[ExpectWindow, ...]:
    """The top-level ``expect:`` list of ``{person, from_s, to_s, attended}`` windows."""
    persons = tuple(p.name for p in knowledge.persons)
    out = []
    for e in root.items("expect"):
        if not isinstance(e.value, dict):
            raise e.error("expected a mapping {person, from_s, to_s, attended}")
        e.check_keys({"person", "from_s", "to_s", "attended"})
        t0 = e.num("from_s", lo=0.0, hi=world.duration_s)
        t1 = e.num("to_s", lo=0.0, hi=world.duration_s)
        if t1 < t0:
            raise e.error(f"to_s {t1:g} is before from_s {t0:g}", "to_s")
        out.append(
            ExpectWindow(e.str("person", world.person, choices=persons), t0, t1, _attended(e, "attended", knowledge))
        )
    return tuple(out)


WORLD_KEYS = {
    "seed",
    "duration_s",
    "robot",
    "objects",
    "person",
    "rest",
    "head_motion",
    "truth",
    "timeline",
    "responds_to_gaze",
    "persons",
}


@dataclass
class _Timeline:
    """The timeline's entries by kind, in file order."""

    gazes: list[Gaze] = field(default_factory=list)
    requests: list[Request] = field(default_factory=list)
    hands: list[HandMove] = field(default_factory=list)
    moves: list[ObjectMove] = field(default_factory=list)


def parse_world(root: Node, knowledge: Knowledge) -> World:
    """The ``world`` mapping of ``root``, checked against ``knowledge``: one step per section
    (the neck, the true poses, who acts and where they rest, the head motion, the truth's
    settings, the response to the robot's gaze, the timeline and its order)."""
    w = root.mapping("world")
    w.check_keys(WORLD_KEYS)
    duration = w.num("duration_s", lo=0.1, hi=86400.0)
    pan, tilt = _neck(w, knowledge)
    poses = _true_poses(w, knowledge)
    person, named, rest, rests = _persons(w, knowledge)
    tl = _timeline(w, knowledge, duration, person, named)
    _check_timeline_order(w, knowledge, tl, many=len(named) > 1)
    persons = [p.name for p in knowledge.persons]
    return World(
        w.int("seed", 0, lo=0),
        duration,
        pan,
        tilt,
        poses,
        person,
        rest,
        _head_motion(w),
        _truth_settings(w),
        tuple(tl.gazes),
        tuple(tl.hands),
        tuple(tl.moves),
        requests=tuple(tl.requests),
        responds_to_gaze=_responds_to_gaze(w),
        acting=(person, *(n for n in persons if n in named and n != person)),
        rests=rests,
    )


def _neck(w: Node, knowledge: Knowledge) -> tuple[float, float]:
    """``robot``: the initial neck angles (rad), within the neck's limits."""
    robot = w.mapping("robot")
    robot.check_keys({"pan_deg", "tilt_deg"})
    pan, tilt = np.radians(robot.num("pan_deg", 0.0)), np.radians(robot.num("tilt_deg", 0.0))
    if not knowledge.robot.limits.contains(pan, tilt):
        raise robot.error(
            f"initial neck angles ({np.degrees(pan):.1f}, {np.degrees(tilt):.1f}) deg are outside the neck limits"
        )
    return float(pan), float(tilt)


def _true_poses(w: Node, knowledge: Knowledge) -> dict[str, np.ndarray]:
    """``objects``: the true pose ``T_world_object`` of every object the knowledge names."""
    objs = w.mapping("objects")
    names = [o.name for o in knowledge.objects]
    objs.check_keys(set(names))
    poses: dict[str, np.ndarray] = {}
    for name in names:
        if not objs.has(name):
            raise objs.error(f"missing the true pose of object {name!r}")
        o = objs.mapping(name)
        o.check_keys({"position", "yaw_deg"})
        poses[name] = _T_pose(o)
    return poses


Target = str | tuple[float, float, float]


def _persons(w: Node, knowledge: Knowledge) -> tuple[str, set[str], Target, dict[str, Target]]:
    """``person``, ``persons`` and ``rest``: the scenario's person, the persons named so far (who
    act), the shared rest target and each person's own where ``rest`` is a mapping."""
    persons = [p.name for p in knowledge.persons]
    person = w.str("person", persons[0], choices=tuple(persons))
    named = {person}
    if w.has("persons"):
        for item in w.items("persons"):
            if item.value not in persons:
                raise item.error(f"{item.value!r} is not a person ({', '.join(persons)})")
            named.add(item.value)
    rest: Target = "robot"
    rests: dict[str, Target] = {}
    if w.has("rest") and isinstance(w.child("rest").value, dict):  # {person: target} each their own
        r = w.mapping("rest")
        r.check_keys(set(persons))
        for name in persons:
            if r.has(name):
                rests[name] = _target(r, name, knowledge, name)
                named.add(name)
        rest = rests.pop(person, "robot")
    elif w.has("rest"):
        rest = _target(w, "rest", knowledge, person)
    return person, named, rest, rests


def _head_motion(w: Node) -> HeadMotion:
    hm = HeadMotion()
    if not w.has("head_motion"):
        return hm
    h = w.mapping("head_motion")
    h.check_keys({"shift_s", "jitter_deg", "sway_mm"})
    s = h.vec("shift_s", 2, list(hm.shift_s))
    if not 0.05 <= s[0] <= s[1] <= 5.0:
        raise h.error("expected [shortest, longest] with 0.05 <= shortest <= longest <= 5", "shift_s")
    return HeadMotion(
        (s[0], s[1]),
        h.num("jitter_deg", hm.jitter_deg, lo=0.0, hi=10.0),
        h.num("sway_mm", hm.sway_mm, lo=0.0, hi=50.0),
    )


def _truth_settings(w: Node) -> TruthSettings:
    ts = TruthSettings()
    if not w.has("truth"):
        return ts
    t = w.mapping("truth")
    t.check_keys({"mu", "width", "height", "dwell_s"})
    return TruthSettings(
        t.num("mu", ts.mu, lo=0.01, hi=1.0),
        t.int("width", ts.width, lo=16, hi=4096),
        t.int("height", ts.height, lo=12, hi=4096),
        t.num("dwell_s", ts.dwell_s, lo=0.0, hi=60.0),
    )


def _responds_to_gaze(w: Node) -> RespondsToGaze | None:
    if not w.has("responds_to_gaze"):
        return None
    r = w.mapping("responds_to_gaze")
    r.check_keys({"probability", "latency_s", "hold_s", "otherwise"})
    lat = r.vec("latency_s", 2, [0.4, 1.2])
    if not 0.0 <= lat[0] <= lat[1] <= 10.0:
        raise r.error("expected [shortest, longest] with 0 <= shortest <= longest <= 10", "latency_s")
    return RespondsToGaze(
        r.num("probability", 1.0, lo=0.0, hi=1.0),
        (lat[0], lat[1]),
        r.num("hold_s", 3.0, lo=0.1, hi=600.0),
        r.str("otherwise", "script", choices=("script", "robot")),
    )


def _timeline(w: Node, knowledge: Knowledge, duration: float, person: str, named: set[str]) -> _Timeline:
    """``timeline``: each entry is exactly one of ``TIMELINE_KINDS``; a person named by an entry
    joins ``named`` (who act)."""
    persons = tuple(p.name for p in knowledge.persons)
    out = _Timeline()
    for i, e in enumerate(w.items("timeline", required=False)):
        if not isinstance(e.value, dict):
            raise e.error("expected a mapping")
        kinds = [k for k in TIMELINE_KINDS if k in e.value]
        if len(kinds) != 1:
            raise e.error(f"an entry needs exactly one of {', '.join(TIMELINE_KINDS)}")
        at = e.num("at_s", lo=0.0, hi=duration)
        who = e.str("person", person, choices=persons) if kinds[0] != "move" else person
        if kinds[0] != "move":
            named.add(who)
        if kinds[0] == "look_at":
            out.gazes.append(_gaze_entry(e, i, at, who, knowledge))
        elif kinds[0] == "request":
            out.requests.append(_request_entry(e, i, at, person, knowledge))
        elif kinds[0] == "hand":
            e.check_keys({"at_s", "hand", "to", "duration_s", "person"})
            hand = e.str("hand", choices=HANDS)
            out.hands.append(
                HandMove(i, at, hand, np.array(e.vec("to", 3)), e.num("duration_s", lo=0.01, hi=60.0), who)
            )
        else:
            out.moves.append(_move_entry(e, i, at, knowledge))
    return out


def _gaze_entry(e: Node, i: int, at: float, who: str, knowledge: Knowledge) -> Gaze:
    e.check_keys({"at_s", "look_at", "hold_s", "shift_s", "expect", "offset_deg", "person"})
    expect = _attended(e, "expect", knowledge) if e.has("expect") else None
    shift = e.num("shift_s", lo=0.05, hi=5.0) if e.has("shift_s") else None
    off = e.vec("offset_deg", 2) if e.has("offset_deg") else [0.0, 0.0]
    if max(abs(off[0]), abs(off[1])) > 90.0:
        raise e.error(f"offset_deg {off} must be within [-90, 90] degrees", "offset_deg")
    target = _target(e, "look_at", knowledge, who)
    return Gaze(i, at, target, e.num("hold_s", lo=0.0), shift, expect, (float(off[0]), float(off[1])), who)


def _request_entry(e: Node, i: int, at: float, person: str, knowledge: Knowledge) -> Request:
    e.check_keys({"at_s", "request", "expect", "hidden_by"})
    rq = e.mapping("request")
    rq.check_keys(set(REQUEST_KINDS))
    if len(rq.value) != 1:
        raise e.error(f"a request names exactly one of {', '.join(REQUEST_KINDS)}", "request")
    kind = next(iter(rq.value))
    a = rq.mapping(kind)
    a.check_keys({"person", "object", "timeout_s"})
    return Request(
        i,
        at,
        kind,
        a.str("person", person, choices=tuple(p.name for p in knowledge.persons)),
        a.str("object", choices=tuple(o.name for o in knowledge.objects)),
        a.num("timeout_s", 6.0, lo=0.1, hi=600.0),
        e.str("expect", choices=REQUEST_OUTCOMES) if e.has("expect") else None,
        e.str("hidden_by") if e.has("hidden_by") else None,
    )


def _move_entry(e: Node, i: int, at: float, knowledge: Knowledge) -> ObjectMove:
    e.check_keys({"at_s", "move", "to", "yaw_deg", "duration_s"})
    names = [o.name for o in knowledge.objects]
    name = e.str("move")
    if name not in names:
        raise e.error(f"{name!r} is not an object ({', '.join(names)})", "move")
    T = make_T(rot_z(np.radians(e.num("yaw_deg", 0.0))), np.array(e.vec("to", 3)))
    return ObjectMove(i, at, name, T, e.num("duration_s", 0.0, lo=0.0, hi=60.0))


def _check_timeline_order(w: Node, knowledge: Knowledge, tl: _Timeline, many: bool) -> None:
    """Each person's gazes and each of their hands, and each object's moves, in time order without
    overlap (``_check_order``); ``many``: name the person in the error."""
    node = w.child("timeline") if w.has("timeline") else w
    for who in (p.name for p in knowledge.persons):
        mine = f"{who}'s " if many else ""
        _check_order(node, [(g.index, g.at_s, g.at_s, f"{mine}look_at") for g in tl.gazes if g.person == who])
        for hand in HANDS:
            mine_hand = [h for h in tl.hands if h.hand == hand and h.person == who]
            _check_order(node, [(h.index, h.at_s, h.at_s + h.duration_s, f"{mine}hand {hand}") for h in mine_hand])
    for name in (o.name for o in knowledge.objects):
        _check_order(
            node, [(m.index, m.at_s, m.at_s + m.duration_s, f"move {name}") for m in tl.moves if m.name == name]
        )


def _check_order(tl: Node, spans: list[tuple[int, float, float, str]]) -> None:
    """Entries of one kind (one hand, one object, the gaze) must come in time order, without overlap."""
    for (_, _, end0, what), (i, start1, _, _) in zip(spans, spans[1:], strict=False):
        if start1 < end0 or (what.endswith("look_at") and start1 <= end0):
            raise tl.child(i).error(
                f"{what}: at_s {start1:g} must come after the previous one (ends at {end0:g} s)", "at_s"
            )


__all__ = [
    "ExpectWindow",
    "Gaze",
    "HandMove",
    "HeadMotion",
    "ObjectMove",
    "Request",
    "RespondsToGaze",
    "Scenario",
    "ScenarioError",
    "TruthSettings",
    "World",
    "load_scenario",
    "parse_scenario",
    "parse_world",
]
