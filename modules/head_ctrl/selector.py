"""Which head target head_ctrl follows, without I/O: GEO's own, or attention_behaviour's point.

attention_behaviour arbitrates; it does not relay. Its ``BehaviourState`` is a selector: under
``follow`` head_ctrl takes GEO's head target of the followed person straight from GEO (the marker
frame to head target path is then exactly the one without a behaviour component), under
``eye_contact``, ``direct`` and ``rest`` the state's own point (``aim``; none: hold the head).
Without a selector, or with one older than ``stale_s`` (attention_behaviour not running, or
dead), head_ctrl follows GEO's head target of ``fallback_person`` (head_ctrl's ``--follow-person``;
empty: GEO's latest of any person), as it did before the behaviour component existed. GEO's
targets on the robot itself (``ROBOT_TARGETS``) are never followed: a
person looking at the robot is eye contact, attention_behaviour's to decide.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shared_attention.interfaces.messages import BehaviourState, HeadTarget

#: GEO target names that are the robot itself (the robot as a target): never a point to look at.
ROBOT_TARGETS = frozenset({"robot"})


@dataclass(frozen=True)
class Pick:
    """The target to follow now: ``key`` changes when it is a new one; ``p_world`` None: hold."""

    key: tuple
    source: str  # "geo" or "attention_behaviour"
    name: str
    p_world: tuple[float, float, float] | None
    stamp_ns: int


@dataclass
class TargetSelector:
    stale_s: float = 0.5
    geo: dict[str, HeadTarget] = field(default_factory=dict)  # person -> latest
    last_geo: HeadTarget | None = None
    state: BehaviourState | None = None
    state_recv_ns: int = 0
    followed_keys: dict[str, tuple] = field(default_factory=dict)  # person -> key of the last followable
    fallback_person: str = ""  # whom to follow without a fresh selector ("": GEO's latest of anyone)

    def on_geo(self, ht: HeadTarget, now_ns: int = 0) -> HeadTarget | None:
        """Store GEO's target; it, when it is followable now (for the follow path's latency)."""
        self.geo[ht.person] = ht
        self.last_geo = ht
        return self._newly_followable(ht) if self.follows_geo(ht, now_ns) else None

    def on_behaviour(self, st: BehaviourState, recv_ns: int) -> HeadTarget | None:
        """Store the selector; GEO's target that it makes followable (a switch to follow someone
        whose target came before the switch: that target's path had the behaviour's hop)."""
        self.state, self.state_recv_ns = st, recv_ns
        if st.behaviour != "follow":
            return None
        ht = self.geo.get(st.person)
        return None if ht is None or ht.name in ROBOT_TARGETS else self._newly_followable(ht)

    def _newly_followable(self, ht: HeadTarget) -> HeadTarget | None:
        key = (ht.source, ht.seq, ht.stamp_ns)
        if not ht.valid or self.followed_keys.get(ht.person) == key:
            return None
        self.followed_keys[ht.person] = key
        return ht

    def selector(self, now_ns: int) -> BehaviourState | None:
        """The behaviour's state when fresh, else None (follow GEO's latest)."""
        if self.state is None or (now_ns - self.state_recv_ns) > self.stale_s * 1e9:
            return None
        return self.state

    def follows_geo(self, ht: HeadTarget, now_ns: int) -> bool:
        """Would a GEO head target of ``ht.person`` be followed now (the follow path's latency)?"""
        return ht.name not in ROBOT_TARGETS and self.picks_geo_of(ht.person, now_ns)

    def picks_geo_of(self, person: str, now_ns: int) -> bool:
        """Whether ``pick`` takes GEO's target of ``person`` now: another person's target cannot
        change the pick (until the selector goes stale, which no target changes)."""
        st = self.selector(now_ns)
        if st is None:
            return not self.fallback_person or person == self.fallback_person
        return st.behaviour == "follow" and st.person == person

    def _fallback(self) -> HeadTarget | None:
        return self.geo.get(self.fallback_person) if self.fallback_person else self.last_geo

    def pick(self, now_ns: int) -> Pick | None:
        st = self.selector(now_ns)
        if st is None or st.behaviour == "follow":
            ht = self._fallback() if st is None else self.geo.get(st.person)
            if ht is None:
                return None
            valid = ht.valid and ht.name not in ROBOT_TARGETS
            return Pick(
                ("geo", ht.source, ht.seq, ht.stamp_ns), "geo", ht.name, ht.p_world if valid else None, ht.stamp_ns
            )
        return Pick(
            ("attention_behaviour", st.source, st.seq, st.stamp_ns),
            "attention_behaviour",
            st.target,
            tuple(st.p_world) if st.aim else None,
            st.stamp_ns,
        )
