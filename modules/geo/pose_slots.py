"""Which head poses GEO assesses, chosen by their own stamps so that a replay chooses the same.

The stamp clock is cut into slots one assessment period long (slot = stamp // period). Per
person, the first pose of each new slot starts a cycle; a later pose of the same slot does not
replace it before the cycle has taken it. Which poses are assessed is then a function of the
poses alone, not of when they arrive, as long as GEO keeps up with one slot per cycle.
"""

from __future__ import annotations

from interfaces.messages import HeadPose

#: A stamp this many slots before the last assessed one means its source restarted: start over.
RESTART_SLOTS = 30


class HeadPoseSlots:
    def __init__(self, period_ns: int):
        if period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns}")
        self.period_ns = period_ns
        self._held: dict[str, tuple[HeadPose, int]] = {}  # person -> (pose, receive time ns)
        self._slot: dict[str, int] = {}  # person -> slot of the last pose taken

    def _slot_of(self, msg: HeadPose) -> int:
        return msg.stamp_ns // self.period_ns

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
        """The held poses, for this cycle; their slots become the last assessed ones."""
        held, self._held = self._held, {}
        for m, _ in held.values():
            self._slot[m.person] = self._slot_of(m)
        return list(held.values())
