"""The truth's attention over time: the paper's dwell, with the hysteresis rules GEO documents.

Written from the rules as documented (docs/EVAL.md "The truth", GEO's contract), not from GEO's
code. An element is a *candidate* at a tick when it is a possible target (an object, another
person or the robot, whose centre is then its head; not a fixed obstacle, not the person
themself), its Watch is at least ``mu`` and the angle from the line of sight to its centre of
gravity is at most half the cone. ``instant`` is the candidate closest
to the line of sight, with no dwell. ``attended`` follows the dwell: an element becomes the
attentional object once it has been a candidate for ``dwell_s`` (the closest to the line of sight
of those that have); a candidate keeps its streak through drop-outs up to ``release_s``. The
attentional object stays a candidate while Watch >= mu - ``watch_margin`` and the angle <= half
cone + ``cone_margin_rad``, and yields only to one closer to the axis by more than
``switch_margin_rad``. The margins hold the attentional object only: every other streak is
earned by the strict rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class DwellRules:
    mu: float = 0.5
    cone_deg: float = 30.0
    dwell_s: float = 0.4
    release_s: float = 0.25
    watch_margin: float = 0.05
    cone_margin_rad: float = float(np.radians(2.0))
    switch_margin_rad: float = float(np.radians(2.0))

    @property
    def half_cone_rad(self) -> float:
        return float(np.radians(self.cone_deg)) / 2.0


def instant_choice(seen: dict[str, tuple[float, float]], rules: DwellRules) -> str:
    """The candidate closest to the line of sight, no dwell; ``seen``: name -> (watch, angle_rad)."""
    strict = [(a, n) for n, (w, a) in seen.items() if w >= rules.mu and a <= rules.half_cone_rad]
    return min(strict)[1] if strict else ""


@dataclass
class DwellAttention:
    """One person's attended element over the truth's ticks (seconds of scenario time)."""

    rules: DwellRules
    attended: str = ""
    _streak_from: dict[str, float] = field(default_factory=dict)  # name -> start of its candidate streak
    _last_candidate: dict[str, float] = field(default_factory=dict)
    _t_s: float | None = None

    def reset(self) -> None:
        self.attended, self._t_s = "", None
        self._streak_from.clear()
        self._last_candidate.clear()

    def update(self, t_s: float, seen: dict[str, tuple[float, float]]) -> str:
        r = self.rules
        if self._t_s is not None and t_s < self._t_s:
            self.reset()  # the timeline went back (a restarted simulator): start over
        self._t_s = t_s
        half = r.half_cone_rad
        now: set[str] = set()
        for name, (watch, angle) in seen.items():
            strict = watch >= r.mu and angle <= half
            held = name == self.attended and watch >= r.mu - r.watch_margin and angle <= half + r.cone_margin_rad
            if strict or held:
                now.add(name)
                self._streak_from.setdefault(name, t_s)
                self._last_candidate[name] = t_s
        for name in list(self._streak_from):
            if name not in now and t_s - self._last_candidate[name] > r.release_s + 1e-9:
                del self._streak_from[name], self._last_candidate[name]
        if self.attended and self.attended not in self._streak_from:
            self.attended = ""
        ready = sorted((seen[n][1], n) for n in now if t_s - self._streak_from[n] >= r.dwell_s - 1e-9)
        if ready:
            angle, best = ready[0]
            if not self.attended or (
                best != self.attended
                and (self.attended not in now or angle < seen[self.attended][1] - r.switch_margin_rad)
            ):
                self.attended = best
        return self.attended
