"""Seen objects and attention: the attentional cone, the dwell time, hysteresis and ties.

A pure state machine over time stamps, one per person. An element is a *candidate* when it is
not a fixed obstacle, is visible (``Watch >= mu``) and lies inside the attentional cone (the
angle from the line of sight to its centre of gravity is at most half the cone). It becomes the
attentional object once it has stayed a candidate for ``dwell_s``; if several have, the one
closest to the line of sight wins (ties broken by the smallest angle). A candidate keeps its
dwell through drop-outs shorter than ``release_s``. Hysteresis keeps noise from making the choice
flicker: the attentional object stays a candidate while ``Watch >= mu - watch_margin`` and the
angle is within half the cone plus ``cone_margin_rad``, and only yields to another one that is
closer to the axis by more than ``switch_margin_rad``. The margins hold the attentional object
only: a dwell is earned by the strict rule, so that neither one noisy sample above mu followed by
seconds within the margin, nor a neighbour leaving the cone with the gaze, becomes the attention.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.interfaces.messages import Candidate
from shared_attention.modules.geo.perspective import ElementAssessment


@dataclass
class AttentionConfig:
    mu: float = 0.5
    cone_deg: float = 30.0
    dwell_s: float = 0.4
    release_s: float = 0.25
    watch_margin: float = 0.05
    cone_margin_rad: float = float(np.radians(2.0))
    switch_margin_rad: float = float(np.radians(2.0))

    def validate(self) -> None:
        if not 0.0 < self.mu <= 1.0:
            raise ValueError(f"mu {self.mu} is outside (0, 1]")
        if not 0.0 < self.cone_deg < 180.0:
            raise ValueError(f"cone {self.cone_deg} deg is outside (0, 180)")
        if not 0.0 <= self.dwell_s <= 60.0:
            raise ValueError(f"dwell {self.dwell_s} s is outside [0, 60]")

    @property
    def cone_half_rad(self) -> float:
        return float(np.radians(self.cone_deg) / 2.0)


@dataclass(frozen=True)
class Event:
    kind: str  # "start" or "end"
    element_id: int
    name: str
    stamp_ns: int


@dataclass
class AttentionResult:
    element_id: int  # -1: none
    name: str
    candidates: list[Candidate]
    events: list[Event] = field(default_factory=list)


class AttentionState:
    """One person's attention over time; feed it each assessment with ``update``."""

    def __init__(self, config: AttentionConfig | None = None):
        self.config = config or AttentionConfig()
        self.current: int = -1
        self.current_name = ""
        self._since: dict[int, int] = {}  # element -> start of its candidate streak (ns)
        self._last_ok: dict[int, int] = {}
        self._last_ns: int | None = None

    def update(self, stamp_ns: int, elements: list[ElementAssessment]) -> AttentionResult:
        c = self.config
        if self._last_ns is not None and stamp_ns < self._last_ns:
            raise ValueError(f"attention: time went back from {self._last_ns} to {stamp_ns} ns")
        self._last_ns = stamp_ns
        half = c.cone_half_rad
        by_id = {e.element_id: e for e in elements if not e.fixed}
        ok: set[int] = set()
        for eid, e in by_id.items():
            strict = e.watch >= c.mu and e.angle_rad <= half
            held = eid == self.current and e.watch >= c.mu - c.watch_margin and e.angle_rad <= half + c.cone_margin_rad
            if strict or held:
                ok.add(eid)
                self._since.setdefault(eid, stamp_ns)
                self._last_ok[eid] = stamp_ns
        for eid in list(self._since):
            if eid not in ok and stamp_ns - self._last_ok[eid] > c.release_s * 1e9:
                del self._since[eid], self._last_ok[eid]

        def progress(eid: int) -> float:
            if eid not in self._since:
                return 0.0
            return 1.0 if c.dwell_s <= 0 else min(1.0, (stamp_ns - self._since[eid]) / (c.dwell_s * 1e9))

        events: list[Event] = []
        if self.current >= 0 and self.current not in self._since:
            events.append(Event("end", self.current, self.current_name, stamp_ns))
            self.current, self.current_name = -1, ""
        ready = sorted((by_id[e].angle_rad, e) for e in ok if progress(e) >= 1.0)
        if ready:
            angle, best = ready[0]
            switch = self.current < 0 or (
                best != self.current
                and (self.current not in ok or angle < by_id[self.current].angle_rad - c.switch_margin_rad)
            )
            if switch:
                if self.current >= 0:
                    events.append(Event("end", self.current, self.current_name, stamp_ns))
                self.current, self.current_name = best, by_id[best].name
                events.append(Event("start", best, self.current_name, stamp_ns))
        cands = [
            Candidate(
                element_id=e.element_id,
                name=e.name,
                watch=float(e.watch),
                pr_visible=int(e.pr_visible),
                pr_desired=int(e.pr_desired),
                angle_rad=float(e.angle_rad),
                dwell_progress=float(progress(e.element_id)),
            )
            for e in sorted(by_id.values(), key=lambda x: x.angle_rad)
            if e.angle_rad <= half + c.cone_margin_rad or e.element_id == self.current
        ]
        return AttentionResult(self.current, self.current_name, cands, events)
