"""When the loop cannot keep its rate: say so once, and shed work in a stated order.

A component that paces the loop (GEO: one decision per person per slot of its assessment period)
counts, over windows of ``WINDOW_S``, the decisions it made and the head poses it was offered.
The rate it owes is the lesser of its goal and what its input allows (a quiet input is not an
overload). ``RateGovernor.update`` compares the two and moves one step along ``LEVELS``:

0. ``full``: everything;
1. ``no_images``: no rerun images (the masks and renders logged for the viewer);
2. ``slow_robot_view``: also the robot's-view check (the renders of the robot's cameras that
   complete ``shared``) at ``ROBOT_VIEW_EVERY`` times its period, its last answer carried between.

The person's attention is never shed: every level decides every person on every slot it can.
A step down needs ``DOWN_WINDOWS`` windows in a row under ``DOWN_SHARE`` of the owed rate; a step
up, ``UP_WINDOWS`` windows at or over ``UP_SHARE`` (a slower climb than fall, so that a busy
machine does not toggle it each window). Each change gives one line, the health, to say once (a
log line, the component's state for ``ps``, a rerun text log); no change gives none. Pure: no
clock, no I/O; the component feeds it and acts on its level.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the levels in the order work is shed
LEVELS = ("full", "no_images", "slow_robot_view")
#: what each level sheds, in words (the health line)
SHED = {
    "full": "everything runs",
    "no_images": "rerun images off",
    "slow_robot_view": "rerun images off, the robot's-view check at a third of its rate",
}
#: seconds of one window of counts
WINDOW_S = 2.0
#: a window under this share of the owed rate counts towards a step down
DOWN_SHARE = 0.85
DOWN_WINDOWS = 2
#: a window at or over this share of the owed rate counts towards a step up
UP_SHARE = 0.95
UP_WINDOWS = 5
#: at ``slow_robot_view``, the robot's-view check runs on one cycle of this many per person
ROBOT_VIEW_EVERY = 3


@dataclass(frozen=True)
class Window:
    """One window's counts: its length (s), the decisions made, the poses offered, per person."""

    duration_s: float
    decided: int
    offered: int
    persons: int
    goal_hz: float  # the decisions a second owed per person at full rate


def owed_hz(w: Window) -> float:
    """The decisions a second the window owed in all: the goal per person, or the offered poses'
    rate where that is less (each pose opens at most one slot)."""
    if not w.duration_s > 0 or w.persons < 1:
        raise ValueError(f"a window needs a positive duration and a person, got {w}")
    return min(w.goal_hz * w.persons, w.offered / w.duration_s)


class RateGovernor:
    """Which level the component runs at; ``update`` once a window."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.level = 0
        self._under = 0
        self._over = 0
        self.rate_hz: float | None = None  # the last window's decisions a second
        self.owed_hz: float | None = None

    @property
    def mode(self) -> str:
        return LEVELS[self.level]

    @property
    def images(self) -> bool:
        """Whether rerun images are logged."""
        return self.level < LEVELS.index("no_images")

    def robot_view_due(self, person_cycle: int) -> bool:
        """Whether a person's ``person_cycle``-th cycle runs the robot's-view check."""
        return self.level < LEVELS.index("slow_robot_view") or person_cycle % ROBOT_VIEW_EVERY == 0

    def update(self, w: Window) -> str | None:
        """Take one window's counts; the health line when the level changes, else None."""
        owed = owed_hz(w)
        rate = w.decided / w.duration_s
        self.rate_hz, self.owed_hz = rate, owed
        if owed <= 0:  # no input: nothing owed, nothing to judge
            self._under = self._over = 0
            return None
        share = rate / owed
        self._under = self._under + 1 if share < DOWN_SHARE else 0
        self._over = self._over + 1 if share >= UP_SHARE else 0
        if self._under >= DOWN_WINDOWS and self.level < len(LEVELS) - 1:
            self.level += 1
            self._under = 0
            return self.health()
        if self._over >= UP_WINDOWS and self.level > 0:
            self.level -= 1
            self._over = 0
            return self.health()
        return None

    def health(self) -> str:
        """The component's health in one line."""
        if self.level == 0:
            said = "keeps its rate" if self.rate_hz is None else f"keeps its rate ({self.rate_hz:.1f}/s)"
            return f"{self.name}: ok, {said}: {SHED['full']}"
        return (
            f"{self.name}: behind, {self.rate_hz:.1f} of {self.owed_hz:.1f} decisions/s: {SHED[self.mode]}; "
            "the persons' attention is kept"
        )
