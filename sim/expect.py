"""The author's statements about attention, in force at an instant of the scenario.

Two sources, both written by the scenario's author and never computed: a gaze's ``expect``
(it holds over the gaze's hold, from the head's arrival plus the dwell and one truth tick of
slack to the end of the hold) and the top-level ``expect:`` windows (``from_s`` .. ``to_s``).
The evaluation checks them against the truth (``expect_agreement``).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import Gaze

SLACK_S = 0.2  # a truth tick and the streak's quantisation, after the dwell


@dataclass(frozen=True)
class Statement:
    person: str
    from_s: float
    to_s: float
    attended: str  # "" = none
    source: str  # "gaze <index>" or "window <k>"


def hold_windows(player: WorldPlayer, dwell_s: float, person: str | None = None) -> list[tuple[Gaze, float, float]]:
    """(gaze, from_s, to_s) over which a gaze's ``expect`` holds: its hold, after the dwell
    (``person``'s gazes; the scenario's acting person's by default)."""
    out = []
    segs = player.players[person].segments if person else player.segments
    for k, seg in enumerate(segs):
        if seg.gaze is None:
            continue
        end = min(seg.end_s, segs[k + 1].start_s if k + 1 < len(segs) else player.world.duration_s)
        start = seg.start_s + seg.shift_s + dwell_s + SLACK_S
        if end > start:
            out.append((seg.gaze, start, end))
    return out


def statements(player: WorldPlayer, dwell_s: float) -> list[Statement]:
    """Every statement of the scenario, in time order."""
    out = [
        Statement(name, t0, t1, g.expect, f"gaze {g.index}")
        for name in player.acting
        for g, t0, t1 in hold_windows(player, dwell_s, name)
        if g.expect is not None
    ]
    for k, w in enumerate(player.world.expect):
        out.append(Statement(w.person, w.from_s, w.to_s, w.attended, f"window {k}"))
    return sorted(out, key=lambda s: s.from_s)


class Expectations:
    """The statements indexed per person: what is expected at an instant in O(log n), for the
    truth's every tick over a day's session of thousands of gazes (``expected_at`` scans)."""

    def __init__(self, stmts: list[Statement]):
        by: dict[str, list[Statement]] = {}
        for s in sorted(stmts, key=lambda s: s.from_s):
            by.setdefault(s.person, []).append(s)
        self._index = {}
        for person, ss in by.items():
            reach, top = [], float("-inf")
            for s in ss:
                top = max(top, s.to_s)
                reach.append(top)  # the latest end among this one and those before
            self._index[person] = (ss, reach)

    def at(self, person: str, t_s: float) -> str | None:
        """As ``expected_at``: the first statement (in time order) in force at ``t_s``, None where none.
        The first whose end reaches ``t_s`` in the running maximum is that one, if it has begun."""
        got = self._index.get(person)
        if got is None:
            return None
        ss, reach = got
        j = bisect.bisect_left(reach, t_s)
        return ss[j].attended if j < len(ss) and ss[j].from_s <= t_s else None


def expected_at(stmts: list[Statement], person: str, t_s: float) -> str | None:
    """What the author expects ``person`` to attend at ``t_s`` ("" none), None where nothing is said."""
    for s in stmts:
        if s.person == person and s.from_s <= t_s <= s.to_s:
            return s.attended
    return None
