"""GEO picks the head poses it assesses by their stamps: the same poses whenever it wakes."""

from __future__ import annotations

import numpy as np
from shared_attention.interfaces.messages import HeadPose, Pose
from shared_attention.modules.geo.pose_slots import HeadPoseSlots

PERIOD_NS = 33_333_333


def _pose(stamp_ns: int, person: str = "alice") -> HeadPose:
    return HeadPose(
        stamp_ns=stamp_ns,
        person=person,
        T_world_head=Pose((0.0, 0.0, 1.2), (0, 0, 0, 1)),
        gaze_origin_m=(0.0, 0.0, 1.2),
        gaze_dir=(1.0, 0.0, 0.0),
        rms_mm=1.0,
        markers_used=5,
    )


def _assessed(stamps: list[int], wake_every: int, lag: int) -> list[int]:
    """Feed poses; a cycle runs ``lag`` poses after the first due one (GEO busy or slow to wake),
    checking every ``wake_every`` poses otherwise."""
    slots, out, pending = HeadPoseSlots(PERIOD_NS), [], None
    for i, s in enumerate(stamps):
        slots.offer(_pose(s), s)
        if pending is None and i % wake_every == 0 and slots.due():
            pending = i + lag
        if pending is not None and i >= pending:
            out += [m.stamp_ns for m, _ in slots.take()]
            pending = None
    return out


def test_the_same_poses_are_assessed_however_late_the_cycles_run():
    rng = np.random.default_rng(3)
    stamps = np.cumsum(rng.normal(8_333_333, 1_500_000, 600)).astype(np.int64) + 10**12  # 120 Hz, jittered
    stamps.sort()
    stamps = [int(s) for s in stamps]
    # up to two poses (17 ms) late, less than a slot (33 ms): the choice does not change
    runs = [_assessed(stamps, wake_every=w, lag=lag) for w, lag in ((1, 0), (1, 1), (1, 2), (2, 0), (2, 1))]
    assert all(r == runs[0] for r in runs), [len(r) for r in runs]
    slots = [s // PERIOD_NS for s in runs[0]]
    assert slots == sorted(set(slots))  # one pose per slot, each the first of its slot
    first_of_slot = {}
    for s in stamps:
        first_of_slot.setdefault(s // PERIOD_NS, s)
    assert runs[0] == [first_of_slot[k] for k in slots]
    assert 0.9 * len(first_of_slot) <= len(runs[0]) <= len(first_of_slot)  # ~30 Hz


def test_a_source_that_restarts_its_clock_is_assessed_again_at_once():
    slots = HeadPoseSlots(PERIOD_NS)
    slots.offer(_pose(100 * PERIOD_NS), 0)
    assert slots.due()
    slots.take()
    slots.offer(_pose(100 * PERIOD_NS + 1000), 0)
    assert not slots.due()  # same slot
    slots.offer(_pose(2 * PERIOD_NS), 0)  # 98 slots back: a restarted source
    assert slots.due()
    assert [m.stamp_ns for m, _ in slots.take()] == [2 * PERIOD_NS]


def test_several_persons_cycles_interleave_each_on_its_own_slots():
    """Two persons' poses come from the same marker frames; their slots are half a period apart,
    so each cycle takes one person's pose (the first of that person's slot) and the two persons'
    cycles alternate, each person still at one pose a slot."""
    slots = HeadPoseSlots(PERIOD_NS, ("alice", "bob"))
    taken: list[tuple[str, int]] = []
    t = 10**12
    for _ in range(240):  # 2 s at 120 Hz
        t += 8_333_333
        for name in ("alice", "bob"):
            slots.offer(_pose(t, name), t)
        if slots.due():
            got = slots.take()
            assert len(got) == 1 or not taken, [m.person for m, _ in got]  # both only at the start
            taken += [(m.person, m.stamp_ns) for m, _ in got]
    persons = [p for p, _ in taken[2:]]
    assert all(a != b for a, b in zip(persons, persons[1:], strict=False))  # alternating
    for name, phase in (("alice", 0), ("bob", PERIOD_NS // 2)):
        stamps = [s for p, s in taken if p == name]
        assert 55 <= len(stamps) <= 61  # ~30 Hz each
        first = {}
        for s in range(10**12 + 8_333_333, t + 1, 8_333_333):
            first.setdefault((s - phase) // PERIOD_NS, s)
        assert stamps == [first[(s - phase) // PERIOD_NS] for s in stamps]  # the first of each slot
