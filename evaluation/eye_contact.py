"""Eye contact against the truth: each time the acting person attends the robot, does GEO report
``mutual_gaze`` (the person attends the robot while the robot looks at their face), and how soon?

A truth phase on ``robot`` (consecutive truth samples whose ``attended`` is the robot) that lasts
at least ``min_phase_s`` is due one, where the robot attends that person (its behaviour names the
person at some time of the phase; with several persons it can look at one face only): a
``mutual_gaze`` start of that person from GEO's ``interactions`` within the phase, or one still in
force at its start (begun before it, not ended: a deployment's start-up holds the timeline while
GEO already sees the person at rest look at the robot). Its delay runs from the phase's start; a
due phase without one is missed.
"""

from __future__ import annotations

ROBOT = "robot"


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

    def engaged(person: str, t0: int, t1: int) -> bool:
        """The robot's behaviour names ``person`` at some time in [t0, t1] (no behaviour: always)."""
        if not switches:
            return True
        before = [m for m in switches if m.stamp_ns <= t0]
        during = [m for m in switches if t0 < m.stamp_ns <= t1]
        return any(m.person == person for m in before[-1:] + during)

    detail = []
    for person, t0, t1 in robot_phases(truth):
        if (t1 - t0) * 1e-9 < min_phase_s or not engaged(person, t0, t1):
            continue
        # a mutual gaze already on at the phase's start counts from there
        hit = next((m for m in starts if person in m.persons and t0 - 5e8 <= m.stamp_ns <= t1), None)
        if hit is None and on_at(person, t0):
            hit = next(m for m in reversed(events) if person in m.persons and m.stamp_ns <= t0)
        detail.append(
            {
                "person": person,
                "phase_s": round((t1 - t0) * 1e-9, 2),
                "mutual_gaze_after_s": None if hit is None else round(max(0.0, (hit.stamp_ns - t0) * 1e-9), 3),
            }
        )
    out: dict = {"mutual_gaze_due": len(detail)}
    if detail:
        out["mutual_gaze_missed"] = sum(d["mutual_gaze_after_s"] is None for d in detail)
        out["mutual_gaze_detail"] = detail
        got = [d["mutual_gaze_after_s"] for d in detail if d["mutual_gaze_after_s"] is not None]
        out["mutual_gaze_max_s"] = max(got) if got else None
    return out
