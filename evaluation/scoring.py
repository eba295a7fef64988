"""Scores of a session against the simulator's ground truth (sim/truth.py: attention decided
from the true world by the paper's rules, published at every tick of the truth's clock).

Times are the messages' own ``stamp_ns`` (source times) so that processing delays do not blur
the comparison:

- a **phase** is a maximal interval of constant ``attended`` truth lasting at least
  ``min_phase_s``, whatever caused it. It is correct when, over its last ``settle_tail_s``, GEO's
  attention equals the attended element and is shared (the robot looks at it and sees it; a
  phase of the robot itself needs no sharing: the robot cannot look at its own head; nor, with
  the attention_behaviour component, while the robot follows another person or leads, or within
  ``dwell_s + grace_s`` of its switch to following this person: its head is on its way), or,
  where the truth says the robot looks at it and cannot see it (``robot_hidden``: in the true
  world the robot's cameras see it with Watch < mu, another object in the way), GEO's attention
  equals it (sharing is then impossible, whatever GEO does; ``phases_robot_hidden`` counts them); a
  phase of none is correct when GEO says none there and sends no valid head target (the head
  does not turn toward an object) from ``dwell_s + grace_s`` after its start to its end;
- **frame agreement** is the share of GEO's attention messages equal to the truth at their
  stamp, leaving out the ``dwell_s + grace_s`` after each change of the truth and after its first
  tick (and the truth tick before a change: the truth's clock quantises the change) and the stretches
  between two truth ticks more than two periods apart (``truth_max_gap_s`` reports the longest);
- a **reaction** is due at every change of the truth that starts a phase (a gaze shift, a moved
  object, a moved hand, an occluder taken away). It is timed from the start of the truth's
  ``instant`` streak that led to the change (the element entering the cone or becoming visible;
  the change itself for none) to GEO's first attention on the new element, shared, or none;
  ``reactions_missed`` counts the due reactions that never came;
- **spurious_events** counts GEO's attention start events on an element that the truth does not
  attend within ``event_tolerance_s`` of the event, at a tick or at a step of its dwell rules
  between ticks (``attended_between``; a glance shorter than the dwell gives none); where the
  truth left a gap of more than two periods across either end of that window (its task starved),
  the tick beyond the gap counts too;
- **expect_agreement** is the share of truth ticks where the author's statement in force
  (``expect``: a gaze's expect over its hold, or a top-level window) equals the truth;
- **latency** is ``sent_ns - stamp_ns`` of the valid head targets: from the marker frame to the
  head target it causes, dwell excluded by construction (of all of them, "no target" included,
  in a run where nothing is ever attended).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from shared_attention.evaluation.head_errors import score_heads


@dataclass(frozen=True)
class Thresholds:
    dwell_s: float = 0.4
    grace_s: float = 0.6
    min_phase_s: float = 1.0
    settle_tail_s: float = 0.3
    event_tolerance_s: float = 1.0


def _needs_sharing(attended: str) -> bool:
    """Whether a correct attention on ``attended`` must also be shared: not for none, not for the
    robot itself (its head is the target; eye contact is scored as mutual gaze, not here)."""
    return bool(attended) and attended != "robot"


def truth_phases(truth: list, min_phase_s: float) -> list[tuple[int, int, str]]:
    """(first, last) indices and the attended element of each maximal run of constant
    ``attended`` lasting at least ``min_phase_s``."""
    runs, start = [], 0
    for i in range(1, len(truth) + 1):
        if i == len(truth) or truth[i].attended != truth[start].attended:
            if (truth[i - 1].stamp_ns - truth[start].stamp_ns) * 1e-9 >= min_phase_s - 1e-9:
                runs.append((start, i - 1, truth[start].attended))
            start = i
    return runs


def cause_index(truth: list, i: int) -> int:
    """Where the change of ``attended`` at index ``i`` began: the start of the ``instant`` streak
    of the new element that ends at ``i`` (``i`` itself when the instant is not it)."""
    target = truth[i].attended
    j = i
    while j > 0 and truth[j - 1].instant == target and truth[j - 1].attended != target:
        j -= 1
    return j


def truth_persons(rec) -> list[str]:
    """The persons the truth speaks of, in the order of their first truth message."""
    return list(dict.fromkeys(s.msg.person for s in sorted(rec.truth, key=lambda s: s.msg.stamp_ns)))


def score(
    rec,
    th: Thresholds = Thresholds(),
    follow: str | None = None,
    view_point: Callable[[float, float], np.ndarray] | None = None,
) -> dict:
    """Scores of the session: one person's at the top level (``follow``, the person whose head
    targets the robot follows; by default the first the truth speaks of). With several acting
    persons, ``persons`` holds each one's scores (``score_person``) and ``interactions`` the
    joint-attention and gaze events checked against the truth (``score_interactions``).

    Whose attention must be shared: with the robot's behaviour switches recorded (the
    attention_behaviour component: its ``latest`` and ``majority`` policies choose whom to follow
    as they go), every person's, wherever the behaviour in force follows them (``leading`` in
    ``score_person`` excuses the others); without them, ``follow``'s alone.

    Each person's head poses are scored against the true head too (evaluation/head_errors.py
    ``score_heads``; ``view_point(pan_rad, tilt_rad)``, the robot's head camera, gives the yaw bins)."""
    names = truth_persons(rec)
    follow = follow if follow in names else (names[0] if names else follow)
    out = {**score_person(rec, follow, th, shared_needed=True), **score_heads(rec, follow, view_point)}
    if len(names) > 1:
        chosen_as_it_goes = bool(getattr(rec, "behaviour", None))
        out["persons"] = {
            n: {
                **score_person(rec, n, th, shared_needed=chosen_as_it_goes or n == follow),
                **score_heads(rec, n, view_point),
            }
            for n in names
        }
        out["follow_person"] = follow
        out["interactions"] = score_interactions(rec, th)
    return out


@dataclass
class PersonStreams:
    """One person's messages in stamp order, and the rules that judge GEO's attention against them
    (who must share it, when the robot leads, the truth in force at a stamp)."""

    person: str | None
    shared_needed: bool
    truth: list
    att: list
    events: list  # samples of GEO's attention events
    heads: list  # samples of the head targets, as received
    targets: list  # the head targets' messages in stamp order
    switches: list  # the robot's behaviour switches in stamp order
    window_ns: int  # dwell_s + grace_s: the time GEO is given after a change
    tick_ns: int  # the truth's period: GEO may lead the truth's quantised change by one tick
    t_truth: list[int] = field(init=False)
    t_att: list[int] = field(init=False)
    t_targets: list[int] = field(init=False)
    t_switches: list[int] = field(init=False)

    @classmethod
    def of(cls, rec, person: str | None, th: Thresholds, shared_needed: bool) -> PersonStreams:
        def mine(s) -> bool:
            return person is None or s.msg.person == person

        truth = sorted((s.msg for s in rec.truth if mine(s)), key=lambda m: m.stamp_ns)
        heads = [s for s in rec.head_targets if mine(s)]
        t_truth = [m.stamp_ns for m in truth]
        return cls(
            person=person,
            shared_needed=shared_needed,
            truth=truth,
            att=sorted((s.msg for s in rec.attention if mine(s)), key=lambda m: m.stamp_ns),
            events=[s for s in rec.events if mine(s)],
            heads=heads,
            targets=sorted((s.msg for s in heads), key=lambda m: m.stamp_ns),
            switches=sorted((s.msg for s in getattr(rec, "behaviour", [])), key=lambda m: m.stamp_ns),
            window_ns=int((th.dwell_s + th.grace_s) * 1e9),
            # the truth's clock quantises its changes (10-12 Hz against GEO's 30 Hz)
            tick_ns=int(np.median(np.diff(t_truth))) if len(t_truth) > 1 else 0,
        )

    def __post_init__(self) -> None:
        self.t_truth = [m.stamp_ns for m in self.truth]
        self.t_att = [m.stamp_ns for m in self.att]
        self.t_targets = [m.stamp_ns for m in self.targets]
        self.t_switches = [m.stamp_ns for m in self.switches]

    def truth_at(self, t_ns: int):
        """The truth in force at ``t_ns`` (the first one before the truth's record)."""
        i = bisect.bisect_right(self.t_truth, t_ns) - 1
        return self.truth[max(i, 0)]

    def leading(self, t_ns: int) -> bool:
        """The robot's head behaviour at ``t_ns`` is not following this person: its own (direct: it
        leads the person's gaze; eye_contact: it looks at a face) or following another person
        (``latest`` and ``majority`` choose whom as they go): nothing for this person to share. Nor
        within ``window_ns`` of a switch to following this person: the head is on its way (the time
        GEO itself is given after the truth changes)."""
        i = bisect.bisect_right(self.t_switches, t_ns) - 1
        if i < 0:
            return False
        b = self.switches[i]
        if b.behaviour in ("direct", "eye_contact"):
            return True
        if b.behaviour == "follow" and self.person is not None and bool(b.person) and b.person != self.person:
            return True
        return b.behaviour == "follow" and t_ns - b.stamp_ns < self.window_ns

    def sharing_done(self, a) -> bool:
        """GEO's attention ``a`` is shared, or needs no sharing (none, the robot, a person the robot
        does not follow, a moment the robot leads: ``leading``), or the truth says the robot, looking
        at the element, cannot see it (sharing impossible in the true world)."""
        return (
            a.shared
            or not (self.shared_needed and _needs_sharing(a.name))
            or self.leading(a.stamp_ns)
            or bool(getattr(self.truth_at(a.stamp_ns), "robot_hidden", False))
        )


def score_person(rec, person: str | None, th: Thresholds = Thresholds(), shared_needed: bool = True) -> dict:
    """``person``'s scores (None: every message, the single-person case). ``shared_needed``: a
    correct attention must also be shared (the robot follows this person); for the others the
    attended element alone is judged (the robot cannot look at two objects at once). One step per
    metric of the module's docstring, in this order."""
    p = PersonStreams.of(rec, person, th, shared_needed)
    out: dict = {"truth_samples": len(p.truth), "attention_samples": len(p.att), "attention_events": len(p.events)}
    if person is not None:
        out["person"] = person
    out.update(latency_scores(p.heads))
    out.update(expect_scores(p.truth))
    if not p.truth or not p.att:
        out.update(phases=0, phase_accuracy=0.0, frame_agreement=0.0, reactions_due=0, reactions=0)
        return out
    runs = truth_phases(p.truth, th.min_phase_s)
    out.update(phase_scores(p, runs, th))
    out.update(frame_scores(p))
    out.update(reaction_scores(p, runs))
    out.update(spurious_scores(p, th))
    return out


def latency_scores(heads: list) -> dict:
    """``sent_ns - stamp_ns`` of the valid head targets (of all of them, "no target" included, in a
    run where nothing is ever attended), median and p95 in ms; empty without head targets."""
    valid = [s.msg for s in heads if s.msg.valid]
    timed = valid or [s.msg for s in heads]  # none attended all along: GEO's "no target" ones
    lat = np.array([(m.sent_ns - m.stamp_ns) * 1e-6 for m in timed])
    if not lat.size:
        return {}
    return {"latency_median_ms": float(np.median(lat)), "latency_p95_ms": float(np.percentile(lat, 95))}


def expect_scores(truth: list) -> dict:
    """The share of truth ticks where the author's ``expect`` in force equals the truth (None: no
    statement anywhere)."""
    stated = [m for m in truth if getattr(m, "expect", "?") != "?"]
    agreement = (sum(m.attended == m.expect for m in stated) / len(stated)) if stated else None
    return {"expect_ticks": len(stated), "expect_agreement": agreement}


def phase_scores(p: PersonStreams, runs: list[tuple[int, int, str]], th: Thresholds) -> dict:
    """Each phase judged over its last ``settle_tail_s`` (a phase of none also by the head targets
    from ``window_ns`` after its start); phases whose end GEO's record does not reach are left out."""
    results = []
    for first, last, attended in runs:
        t0, t1 = p.t_truth[first], p.t_truth[last] - p.tick_ns
        if t1 > p.t_att[-1]:
            continue  # the session ended before GEO's view of the phase's end
        lo = bisect.bisect_left(p.t_att, t1 - int(th.settle_tail_s * 1e9))
        hi = bisect.bisect_right(p.t_att, t1)
        tail = p.att[lo:hi] or p.att[max(0, hi - 1) : hi]  # GEO's latest view of the phase's end
        ok = bool(tail) and all(a.name == attended and p.sharing_done(a) for a in tail)
        hidden = bool(attended) and any(p.truth_at(a.stamp_ns).robot_hidden for a in tail)
        turned = []
        if not attended:
            a, b = bisect.bisect_left(p.t_targets, t0 + p.window_ns), bisect.bisect_right(p.t_targets, t1)
            turned = sorted({m.name for m in p.targets[a:b] if m.valid})
            ok = ok and not turned
        results.append(
            {
                "start_s": p.truth[first].t_s,
                "end_s": p.truth[last].t_s,
                "attended": attended or "none",
                "correct": ok,
                "geo": (tail[-1].name or "none") if tail else "?",
                **({"head_turned_to": turned} if turned else {}),
                **({"robot_hidden": True} if hidden else {}),
            }
        )
    return {
        "phases": len(results),
        "phase_accuracy": float(np.mean([r["correct"] for r in results])) if results else 0.0,
        "phases_robot_hidden": sum(bool(r.get("robot_hidden")) for r in results),
        "phase_detail": results,
    }


def _judged(p: PersonStreams, changes: list[int], t_ns: int) -> bool:
    """Whether GEO's attention stamped ``t_ns`` counts for frame agreement: outside the dwell window
    after a change, not a truth tick before the next change, within the truth's record, and not
    between two truth ticks more than two periods apart (a truth task starved on a loaded machine:
    GEO is not judged against a stale truth)."""
    j = bisect.bisect_right(changes, t_ns) - 1
    if j >= 0 and t_ns - changes[j] < p.window_ns:
        return False
    if j + 1 < len(changes) and changes[j + 1] - t_ns <= p.tick_ns:
        return False  # GEO may complete the same dwell up to a truth tick before the truth
    if t_ns < p.t_truth[0] or t_ns > p.t_truth[-1]:
        return False
    i = bisect.bisect_right(p.t_truth, t_ns)
    return not (0 < i < len(p.t_truth) and p.t_truth[i] - p.t_truth[i - 1] > 2 * p.tick_ns)


def frame_scores(p: PersonStreams) -> dict:
    """Frame agreement where it is judged (``_judged``), the intervals where GEO and the truth
    differ (``frame_disagreements``), and the truth's longest gap and rate."""
    gaps = np.diff(p.t_truth) * 1e-9 if len(p.t_truth) > 1 else np.zeros(0)
    out: dict = {
        "truth_max_gap_s": float(gaps.max()) if gaps.size else None,
        "truth_rate_hz": float(len(gaps) / gaps.sum()) if gaps.size and gaps.sum() > 0 else None,
    }
    # the first tick counts as a change: the truth's dwell starts with the timeline, while GEO's may
    # have settled on the person at rest while the timeline was held (a deployment's start-up)
    truth = p.truth
    changes = [p.t_truth[0]] + [
        p.t_truth[i] for i in range(1, len(truth)) if truth[i].attended != truth[i - 1].attended
    ]
    agree = total = 0
    disagree: list[dict] = []
    for a in p.att:
        if not _judged(p, changes, a.stamp_ns):
            continue
        total += 1
        now = p.truth_at(a.stamp_ns)
        want = now.attended or ""
        agree += a.name == want
        if a.name == want:
            continue
        t_s = now.t_s + (a.stamp_ns - now.stamp_ns) * 1e-9  # merged into intervals
        last = disagree[-1] if disagree else None
        if (
            last
            and last["geo"] == (a.name or "none")
            and last["truth"] == (want or "none")
            and t_s - last["to_s"] < 0.2
        ):
            last["to_s"] = t_s
        else:
            disagree.append({"from_s": t_s, "to_s": t_s, "geo": a.name or "none", "truth": want or "none"})
    out["frame_agreement"] = agree / total if total else 0.0
    out["frame_disagreements"] = disagree
    return out


def reaction_scores(p: PersonStreams, runs: list[tuple[int, int, str]]) -> dict:
    """A reaction is due at every change of the truth that starts a phase; timed from the start of
    the truth's ``instant`` streak that caused it (``cause_index``) to GEO's first attention on the
    new element, shared (``attention_s``: GEO's share, sharing left out)."""
    reactions, detail, missed = [], [], 0
    for first, last, target in runs:
        if first == 0 or p.t_truth[last] > p.t_att[-1]:
            continue  # the run's first phase has no change; GEO's view of the end is missing
        c = cause_index(p.truth, first)
        t_cause = p.t_truth[c]
        k = bisect.bisect_left(p.t_att, t_cause)
        hit = next(
            (a for a in p.att[k:] if a.stamp_ns <= p.t_truth[last] and a.name == target and p.sharing_done(a)), None
        )
        row = {
            "change_s": p.truth[first].t_s,
            "cause_s": p.truth[c].t_s,
            "target": target or "none",
            "from": p.truth[first - 1].attended or "none",
            "looking_at": p.truth[first].looking_at,
        }
        if hit is None:
            missed += 1
            detail.append({**row, "reaction_s": None})
            continue
        reactions.append((hit.stamp_ns - t_cause) * 1e-9)
        seen = next(a for a in p.att[k:] if a.name == target)
        detail.append({**row, "attention_s": (seen.stamp_ns - t_cause) * 1e-9, "reaction_s": reactions[-1]})
    out: dict = {}
    if reactions:
        out["reaction_median_s"] = float(np.median(reactions))
        out["reaction_p95_s"] = float(np.percentile(reactions, 95))
    out.update(reactions_due=len(reactions) + missed, reactions=len(reactions), reactions_missed=missed)
    out["reaction_detail"] = detail
    return out


def spurious_scores(p: PersonStreams, th: Thresholds) -> dict:
    """GEO's attention start events on an element the truth does not attend within
    ``event_tolerance_s`` (at a tick, or between ticks by its dwell rules: ``attended_between``)."""
    tol = int(th.event_tolerance_s * 1e9)
    t_truth, tick = p.t_truth, p.tick_ns
    spurious = []
    for s in p.events:
        ev = s.msg
        if ev.kind != "start":
            continue
        a, b = bisect.bisect_left(t_truth, ev.stamp_ns - tol), bisect.bisect_right(t_truth, ev.stamp_ns + tol)
        if ev.stamp_ns < t_truth[0] or ev.stamp_ns > t_truth[-1]:
            continue  # outside the truth's record: cannot be judged
        # a truth starved on a loaded machine skips instants: a gap across either end of the
        # window is bridged by the tick beyond it (what the truth found once it ran again)
        if 0 < b < len(t_truth) and t_truth[b] - t_truth[b - 1] > 2 * tick:
            b += 1
        if 0 < a < len(t_truth) and t_truth[a] - t_truth[a - 1] > 2 * tick:
            a -= 1
        if b <= a:
            continue
        if not any(m.attended == ev.name or ev.name in getattr(m, "attended_between", ()) for m in p.truth[a:b]):
            spurious.append({"t_s": p.truth_at(ev.stamp_ns).t_s, "name": ev.name})
    return {"spurious_events": len(spurious), "spurious_detail": spurious}


def truth_relations(rec, min_s: float) -> list[dict]:
    """The truth's social relations as intervals: ``joint_attention`` (two or more persons attend
    the same object at the same truth tick; ``persons`` sorted), ``people_gazing`` (A attends B,
    another person) and ``attends_robot`` (the necessary half of a mutual gaze), each lasting at
    least ``min_s``. Ticks of one instant share their stamp (one truth task, every person)."""
    persons = set(truth_persons(rec))
    by_stamp: dict[int, dict[str, str]] = {}
    for s in rec.truth:
        by_stamp.setdefault(s.msg.stamp_ns, {})[s.msg.person] = s.msg.attended
    keys_at: list[tuple[int, set]] = []
    for stamp in sorted(by_stamp):
        att = by_stamp[stamp]
        keys: set = set()
        on: dict[str, list[str]] = {}
        for p, a in att.items():
            if a in persons:
                keys.add(("people_gazing", (p, a), a))
            elif a == "robot":
                keys.add(("attends_robot", (p,), "robot"))
            elif a:
                on.setdefault(a, []).append(p)
        keys |= {("joint_attention", tuple(sorted(ps)), t) for t, ps in on.items() if len(ps) >= 2}
        keys_at.append((stamp, keys))
    out: list[dict] = []
    open_: dict = {}
    for i, (stamp, keys) in enumerate(keys_at):
        for k in keys - set(open_):
            open_[k] = stamp
        last = i == len(keys_at) - 1
        for k in [k for k in open_ if k not in keys or last]:
            t0, t1 = open_.pop(k), stamp
            if (t1 - t0) * 1e-9 >= min_s:
                out.append({"relation": k[0], "persons": list(k[1]), "target": k[2], "from_ns": t0, "to_ns": t1})
    return sorted(out, key=lambda r: r["from_ns"])


def score_interactions(rec, th: Thresholds = Thresholds()) -> dict:
    """GEO's ``joint_attention``, ``people_gazing`` and ``mutual_gaze`` events against the truth.

    Due: each truth relation of at least ``min_phase_s``; found when GEO starts the same relation
    (same persons, same target) between the truth's start less one tick tolerance and its end.
    Spurious: a GEO start that no truth relation of the kind covers within ``event_tolerance_s``
    (a ``mutual_gaze`` needs the truth's person to attend the robot: the robot's half, its look at
    the face, is GEO's own view of the neck)."""
    rel = truth_relations(rec, th.min_phase_s)
    tol = int(th.event_tolerance_s * 1e9)
    starts = [s.msg for s in rec.interactions if s.msg.kind == "start"]
    t0 = min((s.msg.stamp_ns for s in rec.truth), default=0)
    t1 = max((s.msg.stamp_ns for s in rec.truth), default=0)
    out: dict = {}
    detail = []
    for kind in ("joint_attention", "people_gazing"):
        due = [r for r in rel if r["relation"] == kind]
        found = 0
        for r in due:
            ok = any(
                e.relation == kind
                and sorted(e.persons) == sorted(r["persons"])
                and (kind != "joint_attention" or e.target == r["target"])
                and (kind != "people_gazing" or list(e.persons) == r["persons"])
                and r["from_ns"] - tol <= e.stamp_ns <= r["to_ns"]
                for e in starts
            )
            found += ok
            detail.append({**r, "found": ok})
        out[f"{kind}_due"], out[f"{kind}_found"] = len(due), found
    spurious = []
    every = truth_relations(rec, 0.0)
    cover = {"joint_attention": "joint_attention", "people_gazing": "people_gazing", "mutual_gaze": "attends_robot"}
    for e in starts:
        if e.relation not in cover or not t0 <= e.stamp_ns <= t1:
            continue
        want = cover[e.relation]
        if not any(
            r["relation"] == want
            and set(e.persons) == set(r["persons"])
            and r["from_ns"] - tol <= e.stamp_ns <= r["to_ns"] + tol
            for r in every
        ):
            spurious.append({"relation": e.relation, "persons": list(e.persons), "target": e.target})
    out["mutual_gaze_events"] = sum(e.relation == "mutual_gaze" for e in starts)
    out["interaction_spurious"] = len(spurious)
    out["interaction_spurious_detail"] = spurious
    out["interaction_detail"] = detail
    return out
