"""The loop's rate governor (runtime/degrade.py) and GEO's newest-pose intake (no processes)."""

from __future__ import annotations

import pytest
from shared_attention.interfaces.messages import HeadPose, Pose
from shared_attention.modules.geo.pose_slots import HeadPoseSlots
from shared_attention.runtime.degrade import (
    DOWN_WINDOWS,
    LEVELS,
    ROBOT_VIEW_EVERY,
    UP_WINDOWS,
    RateGovernor,
    Window,
    owed_hz,
)

GOAL_HZ = 30.0


def window(rate_hz: float, persons: int = 1, offered_hz: float = 120.0) -> Window:
    return Window(2.0, round(rate_hz * 2.0 * persons), round(offered_hz * 2.0 * persons), persons, GOAL_HZ)


def test_a_loop_that_keeps_its_rate_stays_full_and_says_nothing():
    g = RateGovernor("geo")
    assert all(g.update(window(29.5)) is None for _ in range(20))
    assert g.mode == "full" and g.images and g.robot_view_due(1)
    assert g.health().startswith("geo: ok")


def test_a_loop_behind_sheds_images_first_then_the_robot_view_and_says_each_step_once():
    g = RateGovernor("geo")
    said = [g.update(window(18.0)) for _ in range(DOWN_WINDOWS * 4)]
    lines = [s for s in said if s]
    assert len(lines) == 2  # two steps, one line each, then quiet at the last level
    assert "rerun images off" in lines[0] and "robot's-view" not in lines[0]
    assert "robot's-view check" in lines[1] and "attention is kept" in lines[1]
    assert g.mode == LEVELS[-1] and not g.images
    due = [g.robot_view_due(k) for k in range(1, 3 * ROBOT_VIEW_EVERY + 1)]
    assert sum(due) == 3  # one cycle of ROBOT_VIEW_EVERY


def test_one_slow_window_is_not_an_overload():
    g = RateGovernor("geo")
    for _ in range(10):
        assert g.update(window(10.0)) is None
        assert g.update(window(30.0)) is None
    assert g.mode == "full"


def test_it_climbs_back_one_step_at_a_time_and_slower_than_it_fell():
    g = RateGovernor("geo")
    for _ in range(DOWN_WINDOWS * 2):
        g.update(window(15.0))
    assert g.mode == "slow_robot_view"
    said = [g.update(window(30.0)) for _ in range(UP_WINDOWS * 2)]
    assert [s is not None for s in said].count(True) == 2
    assert said.index(next(s for s in said if s)) == UP_WINDOWS - 1
    assert g.mode == "full" and "ok" in said[-1]


def test_a_quiet_input_is_owed_less_and_is_no_overload():
    g = RateGovernor("geo")
    for _ in range(10):  # the person occluded: 5 poses a second, 5 decisions
        assert g.update(window(5.0, offered_hz=5.0)) is None
    assert g.mode == "full"
    assert owed_hz(window(5.0, persons=3, offered_hz=5.0)) == pytest.approx(15.0)
    assert owed_hz(window(5.0, persons=3)) == pytest.approx(90.0)
    assert g.update(Window(2.0, 0, 0, 1, GOAL_HZ)) is None  # no input at all: nothing owed


def test_a_window_without_time_or_persons_is_refused():
    with pytest.raises(ValueError, match="positive duration"):
        owed_hz(Window(0.0, 1, 1, 1, GOAL_HZ))
    with pytest.raises(ValueError, match="person"):
        owed_hz(Window(1.0, 1, 1, 0, GOAL_HZ))


def _pose(person: str, stamp_ns: int) -> HeadPose:
    return HeadPose(
        stamp_ns=stamp_ns,
        person=person,
        T_world_head=Pose((0.0, 0.0, 1.2), (0, 0, 0, 1)),
        gaze_origin_m=(0.0, 0.0, 1.2),
        gaze_dir=(1.0, 0.0, 0.0),
        rms_mm=1.0,
        markers_used=5,
    )


def test_geo_holds_the_newest_pose_per_person_and_drops_the_stale_ones_unqueued():
    period_ns = 33_333_333
    slots = HeadPoseSlots(period_ns, ("alice", "bob"))
    # a stalled cycle: ten slots' poses of each person arrive before GEO takes any
    for k in range(10):
        for person in ("alice", "bob"):
            slots.offer(_pose(person, (k + 1) * period_ns + period_ns // 2), recv_ns=k)
    taken = slots.take()
    assert sorted(m.person for m, _ in taken) == ["alice", "bob"]  # one each, not ten
    assert all(m.stamp_ns == 10 * period_ns + period_ns // 2 for m, _ in taken)  # the newest slot's pose
    assert slots.take() == [] and not slots.due()  # nothing left queued behind them


def test_ps_carries_each_component_s_health():
    from shared_attention.interfaces.messages import ComponentState
    from shared_attention.runtime.cli import _ps_rows

    line = "geo: behind, 18.0 of 30.0 decisions/s: rerun images off; the persons' attention is kept"
    states = {
        "geo": ComponentState("geo", 11, 0, [], [], [], info={"health": line}),
        "sim": ComponentState("sim", 12, 0, [], [], []),
    }

    class Client:
        def alive(self):
            return list(states)

        def state(self, name):
            return states[name]

    rows = {r["component"]: r for r in _ps_rows(Client())}
    assert rows["geo"]["health"] == line and rows["sim"]["health"] is None
