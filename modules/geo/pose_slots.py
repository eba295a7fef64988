"""Which head poses GEO assesses, chosen by their own stamps so that a replay chooses the same.

The stamp clock is cut into slots one assessment period long. Per person, the first pose of each
new slot starts a cycle for that person; a later pose of the same slot does not replace it before
the cycle has taken it. Which poses are assessed is then a function of the poses alone, not of
when they arrive, as long as GEO keeps up with one slot per cycle.

With several persons, each person's slots are shifted by an equal share of the period (person k
of P: ``k * period / P``): their poses come from the same marker frames, and their cycles then
interleave instead of coming due together, so that a person's head target waits for that
person's render alone, not for everyone's.
"""

from __future__ import annotations

from shared_attention.interfaces.messages import HeadPose

#: A stamp this many slots before the last assessed one means its source restarted: start over.
RESTART_SLOTS = 30


class HeadPoseSlots:
    def __init__(self, period_ns: int, persons: tuple[str, ...] = ()):
        if period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns}")
        self.period_ns = period_ns
        n = max(1, len(persons))
        self._phase_ns = {name: k * period_ns // n for k, name in enumerate(persons)}  # others: 0
        self._held: dict[str, tuple[HeadPose, int]] = {}  # person -> (pose, receive time ns)
        self._slot: dict[str, int] = {}  # person -> slot of the last pose taken

    def _slot_of(self, msg: HeadPose) -> int:
        return (msg.stamp_ns - self._phase_ns.get(msg.person, 0)) // self.period_ns

    def opens_slot(self, msg: HeadPose) -> bool:
        last = self._slot.get(msg.person)
        slot = self._slot_of(msg)
        return last is None or slot > last or slot < last - RESTART_SLOTS

    def offer(self, msg: HeadPose, recv_ns: int) -> None:
        """A pose arrived: held for the next cycle unless the held one opens this same slot."""
        held = self._held.get(msg.person)
        if held is not None and self.opens_slot(held[0]) and self._slot_of(held[0]) == self._slot_of(msg):
            return
        self._held[msg.person] = (msg, recv_ns)

    def due(self) -> bool:
        """Does a held pose open a new slot (the cycle to start now)?"""
        return any(self.opens_slot(m) for m, _ in self._held.values())

    def take(self) -> list[tuple[HeadPose, int]]:
        """The held poses that open a new slot, for this cycle; their slots become the last
        assessed ones. The others stay held until their own slot opens."""
        due = [(m, r) for m, r in self._held.values() if self.opens_slot(m)]
        for m, _ in due:
            del self._held[m.person]
            self._slot[m.person] = self._slot_of(m)
        return due
