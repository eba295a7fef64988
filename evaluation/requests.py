"""The robot requests of a scenario's timeline, made during an evaluated session, and their verdicts.

At each request's ``at_s`` (scenario time) ``RequestRunner`` starts attention_behaviour's
``direct_attention`` activity and waits for its end in a thread of its own, so that the session's
monitor keeps running. Each result row: ``{request, at_s, outcome, reason, hidden_by,
time_to_joint_attention_s, expect, ok, suggestion, suggestion_seen}``; ``suggestion_seen`` is the
truth's own verdict on the suggested spot (sim/gaze_response.py ``visible_if_looked_at``: the
object moved there, the person's head turned to it, Watch >= mu by ray casting).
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


def suggestion_seen(scenario: Scenario, r: Request, p_world: list[float] | None) -> bool | None:
    """The truth's check of a suggested spot at the request's time; None without a spot."""
    if p_world is None:
        return None
    k, w = scenario.knowledge, scenario.world
    player = WorldPlayer(k, replace(w, person=r.person))
    st = player.state(r.at_s)
    T = st.T_world_objects[r.object].copy()
    T[:3, 3] = np.asarray(p_world, dtype=float)
    st = replace(st, T_world_objects={**st.T_world_objects, r.object: T})
    oracle = TruthOracle(k, w.truth.mu, w.truth.width, w.truth.height, w.truth.dwell_s)
    return visible_if_looked_at(oracle, k.person(r.person), st, r.object, w.pan_rad, w.tilt_rad)


def verdict(r: Request, res: dict) -> tuple[bool, str]:
    """Does the outcome meet the author's ``expect`` (and ``hidden_by``)? With no expect: not an error."""
    if "error" in res:
        return False, res["error"]
    if r.expect is not None and res.get("outcome") != r.expect:
        return False, f"outcome {res.get('outcome')} != expected {r.expect} ({res.get('reason') or '-'})"
    if r.hidden_by is not None and res.get("hidden_by") != r.hidden_by:
        return False, f"hidden_by {res.get('hidden_by') or '-'} != expected {r.hidden_by}"
    return True, ""


class RequestRunner:
    def __init__(self, client: Client, scenario: Scenario):
        self.client, self.scenario = client, scenario
        self.pending = sorted(scenario.world.requests, key=lambda r: r.at_s)
        self.rows: list[dict] = []
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()

    def made_any(self) -> bool:
        """Did the scenario ask for anything (made, running or still due)?"""
        return bool(self.rows or self._threads or self.pending)

    def next_at_s(self) -> float | None:
        return self.pending[0].at_s if self.pending else None

    def poll(self, t_s: float) -> None:
        while self.pending and self.pending[0].at_s <= t_s:
            r = self.pending.pop(0)
            th = threading.Thread(target=self._run, args=(r,), name=f"request-{r.index}", daemon=True)
            th.start()
            self._threads.append(th)

    def _run(self, r: Request) -> None:
        try:
            started = self.client.call("attention_behaviour", r.kind, r.args(), timeout_s=5.0)
            st = self.client.wait_activity("attention_behaviour", started["activity_id"], r.timeout_s + GRACE_S)
            if st["status"] != "done":
                res = {"error": f"activity {st['status']}: {st.get('error') or 'no end'}"}
            else:
                res = dict(st["result"])
        except (ServiceCallError, KeyError, TypeError) as e:
            res = {"error": f"{type(e).__name__}: {e}"}
        ok, why = verdict(r, res)
        sug = res.get("suggestion") or {}
        row = {
            "request": request_text(r),
            "at_s": r.at_s,
            "outcome": res.get("outcome", "error"),
            "reason": res.get("reason", res.get("error", "")),
            "hidden_by": res.get("hidden_by", ""),
            "time_to_joint_attention_s": res.get("time_to_joint_attention_s"),
            "expect": r.expect,
            "ok": ok,
            "why": why,
            "suggestion": sug.get("p_world"),
        }
        if res.get("outcome") == "not_visible":
            row["suggestion_seen"] = suggestion_seen(self.scenario, r, sug.get("p_world"))
            if row["suggestion_seen"] is not True:
                row["ok"], row["why"] = False, row["why"] or "no suggested spot the person would see"
        with self._lock:
            self.rows.append(row)

    def finish(self, timeout_s: float = 30.0) -> list[dict]:
        """Wait for the requests still running; those never started are reported as not made."""
        for th in self._threads:
            th.join(timeout_s)
        for r in self.pending:
            self.rows.append(
                {
                    "request": request_text(r),
                    "at_s": r.at_s,
                    "outcome": "not_made",
                    "reason": "the session ended first",
                    "expect": r.expect,
                    "ok": False,
                    "why": "not made",
                    "time_to_joint_attention_s": None,
                }
            )
        return sorted(self.rows, key=lambda x: x["at_s"])
