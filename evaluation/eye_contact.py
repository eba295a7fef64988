"""Eye contact against the truth: each time the acting person attends the robot, does GEO report
``mutual_gaze`` (the person attends the robot while the robot looks at their face), and how soon?

A truth phase on ``robot`` (consecutive truth samples whose ``attended`` is the robot) that lasts
at least ``min_phase_s`` is due one where the robot seeks that person's eyes for at least
``MIN_CONTACT_S`` of it without a break (its behaviour is ``eye_contact`` with the person, or the
eye contact of a ``direct`` request: with several persons at the robot it can look at one face
only, and a behaviour that only follows the person, or turns to them for a moment, cannot make
eye contact): a ``mutual_gaze`` start of that person from GEO's ``interactions`` within the phase,
or one still in force at its start (begun before it, not ended: a deployment's start-up holds the
timeline while GEO already sees the person at rest look at the robot). Its delay runs from the
later of the phase's start and the eye contact's; a due phase without one is missed. Without any
behaviour switch recorded (no attention_behaviour) every phase is due, from its start.
"""

from __future__ import annotations

ROBOT = "robot"
#: The least unbroken time of a phase for which the robot seeks a person's eyes before a mutual gaze
#: is due: the head's turn to the face and GEO's cycles.
MIN_CONTACT_S = 1.0


def contact_intervals(switches: list, person: str, until_ns: int) -> list[tuple[int, int]]:
    """(start_ns, end_ns) of the times the robot's behaviour seeks ``person``'s eyes, from the
    behaviour switches in time order (each in force until the next; the last until ``until_ns``)."""
    out = []
    for k, m in enumerate(switches):
        end = switches[k + 1].stamp_ns if k + 1 < len(switches) else until_ns
        seeks = m.person == person and (
            m.behaviour == "eye_contact" or (m.behaviour == "direct" and m.phase == "eye_contact")
        )
        if seeks and end > m.stamp_ns:
            if out and out[-1][1] == m.stamp_ns:
                out[-1] = (out[-1][0], end)  # a switch that keeps the eye contact: one interval
            else:
                out.append((m.stamp_ns, end))
    return out


def robot_phases(truth: list) -> list[tuple[str, int, int]]:
    """(person, start_ns, end_ns) of each run of truth samples attending the robot."""
    out: list[tuple[str, int, int]] = []
    open_: dict[str, int] = {}
    last: dict[str, int] = {}
    for m in sorted(truth, key=lambda m: m.stamp_ns):
        if m.attended == ROBOT:
            open_.setdefault(m.person, m.stamp_ns)
        elif m.person in open_:
            out.append((m.person, open_.pop(m.person), m.stamp_ns))
        last[m.person] = m.stamp_ns
    out += [(p, t0, last[p]) for p, t0 in open_.items()]
    return sorted(out, key=lambda x: x[1])


def score_mutual_gaze(rec, min_phase_s: float = 2.0) -> dict:
    truth = [s.msg for s in rec.truth]
    events = sorted(
        (s.msg for s in getattr(rec, "interactions", []) if s.msg.relation == "mutual_gaze"),
        key=lambda m: m.stamp_ns,
    )
    starts = [m for m in events if m.kind == "start"]

    def on_at(person: str, t_ns: int) -> bool:
        """A mutual gaze of ``person`` begun before ``t_ns`` and not ended by then."""
        mine = [m for m in events if person in m.persons and m.stamp_ns <= t_ns]
        return bool(mine) and mine[-1].kind == "start"

    switches = sorted((s.msg for s in getattr(rec, "behaviour", [])), key=lambda m: m.stamp_ns)
    end_ns = max((m.stamp_ns for m in truth), default=0)

    def contact_from(person: str, t0: int, t1: int) -> int | None:
        """When, in [t0, t1], the first unbroken eye contact of ``MIN_CONTACT_S`` with ``person``
        begins (no behaviour recorded: t0); None when there is none."""
        if not switches:
            return t0
        for a, b in contact_intervals(switches, person, end_ns):
            a, b = max(a, t0), min(b, t1)
            if (b - a) * 1e-9 >= MIN_CONTACT_S - 1e-9:
                return a
        return None

    detail = []
    for person, t0, t1 in robot_phases(truth):
        if (t1 - t0) * 1e-9 < min_phase_s:
            continue
        since = contact_from(person, t0, t1)
        if since is None:
            continue
        # a mutual gaze already on at the phase's start counts from there
        hit = next((m for m in starts if person in m.persons and t0 - 5e8 <= m.stamp_ns <= t1), None)
        if hit is None and on_at(person, t0):
            hit = next(m for m in reversed(events) if person in m.persons and m.stamp_ns <= t0)
        detail.append(
            {
                "person": person,
                "phase_s": round((t1 - t0) * 1e-9, 2),
                "eye_contact_from_s": round((since - t0) * 1e-9, 2),
                "mutual_gaze_after_s": None if hit is None else round(max(0.0, (hit.stamp_ns - since) * 1e-9), 3),
            }
        )
    out: dict = {"mutual_gaze_due": len(detail)}
    if detail:
        out["mutual_gaze_missed"] = sum(d["mutual_gaze_after_s"] is None for d in detail)
        out["mutual_gaze_detail"] = detail
        got = [d["mutual_gaze_after_s"] for d in detail if d["mutual_gaze_after_s"] is not None]
        out["mutual_gaze_max_s"] = max(got) if got else None
    return out
