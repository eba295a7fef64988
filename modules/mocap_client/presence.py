"""Who of the declared persons is present: tracked or lost, since when, and why lost.

``Presence.update`` is a codel over the tracker's outputs of one frame; it says whether the state
changed (someone appeared or was lost) so the shell publishes ``PersonsPresent`` on changes and on a
heartbeat. A person is tracked while a pose was fitted within ``lost_after_s``; a short dropout of the
cap (a stale pose for less than that) does not flicker the state.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared_attention.modules.mocap_client.tracker import TrackOutput


@dataclass
class PersonPresence:
    person: str
    tracked: bool = False
    since_ns: int = 0  # when ``tracked`` last changed (0: never seen)
    last_seen_ns: int = 0  # the last fitted pose's stamp (0: never)
    reason: str = "never seen"  # why lost; "" while tracked
    seen: bool = False  # a pose was ever fitted


class Presence:
    def __init__(self, persons: list[str], lost_after_s: float = 0.5, heartbeat_s: float = 0.5):
        self.state = {p: PersonPresence(p) for p in persons}
        self.lost_after_ns = int(lost_after_s * 1e9)
        self.heartbeat_ns = int(heartbeat_s * 1e9)
        self._last_sent_ns: int | None = None

    def update(self, stamp_ns: int, outs: list[TrackOutput]) -> bool:
        """Fold one frame's outputs in; True when the state should be published (change or heartbeat)."""
        by_person = {o.person: o for o in outs}
        changed = False
        for name, st in self.state.items():
            o = by_person.get(name)
            if o is not None and not o.stale:
                st.last_seen_ns, st.seen = int(stamp_ns), True
            recent = st.seen and stamp_ns - st.last_seen_ns <= self.lost_after_ns
            if recent != st.tracked:
                st.tracked, st.since_ns, changed = recent, int(stamp_ns), True
            if recent:
                st.reason = ""
            elif o is not None and o.stale and o.reason:
                st.reason = o.reason
            elif st.seen and not st.reason:
                st.reason = "lost: no markers"
        due = self._last_sent_ns is None or stamp_ns - self._last_sent_ns >= self.heartbeat_ns
        if changed or due:
            self._last_sent_ns = int(stamp_ns)
            return True
        return False
