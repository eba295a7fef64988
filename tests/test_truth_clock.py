"""The truth's clock (sim/truth_clock.py): a grid of instants, each judged once, however late."""

import pytest
from shared_attention.sim.truth_clock import TruthClock

P = 100


def test_on_time_cycles_judge_one_instant_each():
    c = TruthClock(P)
    assert c.due(1_050, 1_000) == [1_000]  # the latest instant at or before now, nothing before it
    assert c.due(1_149, 1_000) == [1_100]
    assert c.due(1_160, 1_000) == []  # early: the next instant has not come
    assert c.due(1_250, 1_000) == [1_200]


def test_a_late_cycle_judges_every_instant_it_missed_in_order():
    c = TruthClock(P, max_backlog=4)
    c.due(1_000, 1_000)
    assert c.due(1_330, 1_000) == [1_100, 1_200, 1_300]
    assert c.skipped == 0
    assert c.due(1_400, 1_000) == [1_400]


def test_a_starved_task_skips_the_oldest_and_counts_them():
    c = TruthClock(P, max_backlog=2)
    c.due(1_000, 1_000)
    assert c.due(1_750, 1_000) == [1_600, 1_700]
    assert c.skipped == 5
    assert c.due(1_800, 1_000) == [1_800]


def test_before_the_timeline_starts_nothing_is_due_and_a_new_origin_restarts_the_grid():
    c = TruthClock(P)
    assert c.due(500, 1_000) == []
    assert c.due(1_020, 1_000) == [1_000]
    assert c.due(5_130, 5_000) == [5_100]  # resumed at another start: no backlog from the old grid
    assert c.skipped == 0


def test_rates_over_a_jittery_schedule():
    c = TruthClock(P)
    wakes = [1_000 + k * 130 for k in range(100)]  # a task that runs every 1.3 periods
    instants = [t for w in wakes for t in c.due(w, 1_000)]
    assert instants == list(range(1_000, instants[-1] + 1, P))  # none lost, none twice


@pytest.mark.parametrize("period, backlog", [(0, 4), (-5, 4), (P, 0)])
def test_bad_settings_are_refused(period, backlog):
    with pytest.raises(ValueError):
        TruthClock(period, max_backlog=backlog)
