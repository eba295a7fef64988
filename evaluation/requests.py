"""The robot requests of a scenario's timeline, made during an evaluated session, and their verdicts.

At each request's ``at_s`` (scenario time) ``RequestRunner`` starts attention_behaviour's
``direct_attention`` activity and waits for its end in a thread of its own, so that the session's
monitor keeps running. Every request of the timeline gives one result row, whoever it is for
(acting or sitting still) and however it ends: ``{request, person, object, at_s, outcome, reason,
hidden_by, time_to_joint_attention_s, expect, ok, why, suggestion, suggestion_seen}``. ``outcome``
is the activity's (succeeded, not_visible, timeout), or ``error`` (the call or its check failed),
``not_ended`` (still running when the session ended) or ``not_made`` (due after the end).

A row is ``ok`` when every statement its author wrote holds: ``expect`` (the outcome) and
``hidden_by`` (the occluder GEO names; it states a not_visible outcome), and for a not_visible
outcome the truth's own verdict on the suggested spot (``suggestion_seen``: sim/gaze_response.py
``visible_if_looked_at``: the object moved there, the person's head turned to it, Watch >= mu by
ray casting), and for a succeeded one the truth's person attending the object
(``confirm_with_truth``). A statement that cannot be checked (``unchecked_statements``: a ``hidden_by`` that
names no element of the knowledge, or beside an ``expect`` other than not_visible; a request not
ended) fails the row with the reason.
"""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
from shared_attention.runtime.client import Client, ServiceCallError
from shared_attention.sim.gaze_response import visible_if_looked_at
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.truth import TruthOracle
from shared_attention.sim.world import Request, Scenario

#: Wait this much longer than the request's own timeout for the activity's end.
GRACE_S = 15.0


def request_text(r: Request) -> str:
    return f"{r.kind} person={r.person} object={r.object}"


def element_names(knowledge) -> set[str]:
    """What GEO can name as an occluder: the knowledge's objects, obstacles and persons, and the robot."""
    return (
        {o.name for o in knowledge.objects}
        | {o.name for o in knowledge.obstacles}
        | {p.name for p in knowledge.persons}
        | {"robot"}
    )


def unchecked_statements(r: Request, knowledge) -> list[str]:
    """The statements of ``r`` that no outcome can check, in words (empty when each can be)."""
    out = []
    if r.hidden_by is not None:
        if r.hidden_by not in element_names(knowledge):
            out.append(f"hidden_by {r.hidden_by!r} names no object, obstacle or person of the knowledge")
        if r.expect not in (None, "not_visible"):
            out.append(f"hidden_by {r.hidden_by!r} states a not_visible outcome, but expect is {r.expect}")
    return out


def suggestion_seen(scenario: Scenario, r: Request, p_world: list[float] | None) -> bool | None:
    """The truth's check of a suggested spot at the request's time; None without a spot. A person
    who does not act (sits still) is played for it too: only their head's place counts."""
    if p_world is None:
        return None
    k, w = scenario.knowledge, scenario.world
    acting = w.actors if r.person in w.actors else (*w.actors, r.person)
    player = WorldPlayer(k, replace(w, person=r.person, acting=acting))
    st = player.state(r.at_s)
    T = st.T_world_objects[r.object].copy()
    T[:3, 3] = np.asarray(p_world, dtype=float)
    st = replace(st, T_world_objects={**st.T_world_objects, r.object: T})
    oracle = TruthOracle(k, w.truth.mu, w.truth.width, w.truth.height, w.truth.dwell_s)
    return visible_if_looked_at(oracle, k.person(r.person), st, r.object, w.pan_rad, w.tilt_rad)


def verdict(r: Request, res: dict, knowledge=None) -> tuple[bool, str]:
    """Does the outcome meet the author's ``expect`` and ``hidden_by``? With neither: not an error.
    With ``knowledge``, a statement that cannot be checked (``unchecked_statements``) fails first."""
    unchecked = unchecked_statements(r, knowledge) if knowledge is not None else []
    if unchecked:
        return False, "cannot be checked: " + "; ".join(unchecked)
    if "error" in res:
        return False, res["error"]
    if r.expect is not None and res.get("outcome") != r.expect:
        return False, f"outcome {res.get('outcome')} != expected {r.expect} ({res.get('reason') or '-'})"
    if r.hidden_by is not None and res.get("hidden_by") != r.hidden_by:
        return False, f"hidden_by {res.get('hidden_by') or '-'} != expected {r.hidden_by}"
    return True, ""


def result_row(scenario: Scenario, r: Request, res: dict) -> dict:
    """The report of one request from its activity's result ``res`` (or ``{"error": ...}``)."""
    ok, why = verdict(r, res, scenario.knowledge)
    sug = res.get("suggestion") or {}
    row = {
        **_identity(r),
        "outcome": res.get("outcome", "error"),
        "reason": res.get("reason", res.get("error", "")),
        "hidden_by": res.get("hidden_by", ""),
        "time_to_joint_attention_s": res.get("time_to_joint_attention_s"),
        "ok": ok,
        "why": why,
        "suggestion": sug.get("p_world"),
    }
    if res.get("outcome") == "not_visible":
        row["suggestion_seen"] = suggestion_seen(scenario, r, sug.get("p_world"))
        if row["suggestion_seen"] is not True:
            row["ok"], row["why"] = False, row["why"] or "no suggested spot the person would see"
    return row


def unended_row(scenario: Scenario, r: Request, outcome: str, reason: str) -> dict:
    """The report of a request with no result: ``not_made`` or ``not_ended``; it fails, its
    statements unchecked."""
    unchecked = unchecked_statements(r, scenario.knowledge)
    why = f"{outcome.replace('_', ' ')}: {reason}" + ("; " + "; ".join(unchecked) if unchecked else "")
    return {
        **_identity(r),
        "outcome": outcome,
        "reason": reason,
        "hidden_by": "",
        "time_to_joint_attention_s": None,
        "ok": False,
        "why": why,
    }


def _identity(r: Request) -> dict:
    return {
        "request": request_text(r),
        "person": r.person,
        "object": r.object,
        "at_s": r.at_s,
        "timeout_s": r.timeout_s,
        "expect": r.expect,
        "expect_hidden_by": r.hidden_by,
    }


#: The truth must show the person attending the object within this long after the request's timeout (s).
TRUTH_CONFIRM_S = 1.5


def confirm_with_truth(rows: list[dict], truth: list) -> list[dict]:
    """Each succeeded request's ``truth_attended``: whether the truth (``GroundTruth`` messages of
    the session) has the person attending the object between the request and ``TRUTH_CONFIRM_S``
    after its timeout (a request succeeds within its timeout; ``time_to_joint_attention_s`` runs
    from the robot's gaze on the object, not from the request); False fails the row. None where
    the truth does not speak of the person (who sits still)."""
    by_person: dict[str, list] = {}
    for m in truth:
        by_person.setdefault(m.person, []).append(m)
    for q in rows:
        if q.get("outcome") != "succeeded":
            continue
        ticks = by_person.get(q.get("person"), [])
        if not ticks:
            q["truth_attended"] = None
            continue
        end = q["at_s"] + q["timeout_s"] + TRUTH_CONFIRM_S
        q["truth_attended"] = any(q["at_s"] <= m.t_s <= end and m.attended == q["object"] for m in ticks)
        if not q["truth_attended"] and q.get("ok"):
            q["ok"] = False
            q["why"] = f"the truth has {q['person']} attend no {q['object']} by {end:.1f} s"
    return rows


class RequestRunner:
    """The timeline's requests, each made when due in a thread of its own; ``finish`` gives a row
    for every one of them, made or not."""

    def __init__(self, client: Client, scenario: Scenario):
        self.client, self.scenario = client, scenario
        self.pending = sorted(scenario.world.requests, key=lambda r: r.at_s)
        self.rows: list[dict] = []
        self._running: dict[int, tuple[Request, threading.Thread]] = {}
        self._lock = threading.Lock()

    def made_any(self) -> bool:
        """Did the scenario ask for anything (made, running or still due)?"""
        return bool(self.rows or self._running or self.pending)

    def next_at_s(self) -> float | None:
        return self.pending[0].at_s if self.pending else None

    def poll(self, t_s: float) -> None:
        while self.pending and self.pending[0].at_s <= t_s:
            r = self.pending.pop(0)
            th = threading.Thread(target=self._run, args=(r,), name=f"request-{r.index}", daemon=True)
            with self._lock:
                self._running[r.index] = (r, th)
            th.start()

    def _run(self, r: Request) -> None:
        try:
            row = result_row(self.scenario, r, self._call(r))
        except Exception as e:  # the check itself failed: the request is reported, failed, with why
            row = unended_row(self.scenario, r, "error", f"its check failed: {type(e).__name__}: {e}")
        with self._lock:
            if self._running.pop(r.index, None) is not None:  # else finish() has reported it not ended
                self.rows.append(row)

    def _call(self, r: Request) -> dict:
        """The activity's result, or ``{"error": ...}`` when it could not be made or did not end."""
        try:
            started = self.client.call("attention_behaviour", r.kind, r.args(), timeout_s=5.0)
            st = self.client.wait_activity("attention_behaviour", started["activity_id"], r.timeout_s + GRACE_S)
        except (ServiceCallError, KeyError, TypeError, TimeoutError) as e:
            return {"error": f"{type(e).__name__}: {e}"}
        if st["status"] != "done":
            return {"error": f"activity {st['status']}: {st.get('error') or 'no end'}"}
        return dict(st["result"])

    def finish(self, timeout_s: float = 30.0) -> list[dict]:
        """Wait for the requests still running; every request of the timeline has its row then: those
        still running after ``timeout_s`` are ``not_ended``, those never started ``not_made``."""
        with self._lock:
            running = list(self._running.values())
        for _, th in running:
            th.join(timeout_s)
        with self._lock:
            for r, _ in self._running.values():
                self.rows.append(unended_row(self.scenario, r, "not_ended", "still running when the session ended"))
            self._running.clear()
            for r in self.pending:
                self.rows.append(unended_row(self.scenario, r, "not_made", "the session ended first"))
            self.pending = []
            return sorted(self.rows, key=lambda x: x["at_s"])
