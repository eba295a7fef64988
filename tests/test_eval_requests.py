"""The evaluation's robot requests without Zenoh: verdicts against expect and hidden_by, the truth's
check of a suggested spot and of a success, every request of every person reported (acting or not,
ended or not), statements that cannot be checked, the request tallies, and random scenes that carry
a request."""

from __future__ import annotations

import time
from pathlib import Path

from shared_attention.evaluation.requests import (
    RequestRunner,
    confirm_with_truth,
    suggestion_seen,
    unchecked_statements,
    verdict,
)
from shared_attention.evaluation.run import format_requests, judge, person_rows
from shared_attention.interfaces.messages import GroundTruth, Pose
from shared_attention.sim.random_scene import random_scenario
from shared_attention.sim.scenario_spec import parse_random, scenario_name
from shared_attention.sim.world import load_scenario, parse_scenario


def test_verdict_against_expect_and_hidden_by():
    (r,) = load_scenario("direct_hidden").world.requests
    assert verdict(r, {"outcome": "not_visible", "hidden_by": "toolbox"}) == (True, "")
    ok, why = verdict(r, {"outcome": "not_visible", "hidden_by": "laptop"})
    assert not ok and "hidden_by laptop" in why
    ok, why = verdict(r, {"outcome": "timeout", "reason": "no attention"})
    assert not ok and "timeout != expected not_visible" in why
    assert verdict(r, {"error": "unavailable: no reply"}) == (False, "unavailable: no reply")


def test_the_truth_checks_a_suggested_spot():
    sc = load_scenario("direct_hidden")
    (r,) = sc.world.requests
    assert suggestion_seen(sc, r, [0.56, 0.02, 0.775]) is False  # where it is: behind the toolbox
    assert suggestion_seen(sc, r, [0.50, -0.25, 0.775]) is True  # beside it
    assert suggestion_seen(sc, r, None) is None


def test_requests_fail_the_run_and_are_tallied():
    rows = [
        {
            "scenario": "direct_visible",
            "phases": 2,
            "phase_accuracy": 1.0,
            "frame_agreement": 1.0,
            "expect_agreement": 1.0,
            "spurious_events": 0,
            "latency_median_ms": 10,
            "latency_p95_ms": 20,
            "reaction_p95_s": 0.5,
            "reactions": 1,
            "reactions_due": 1,
            "requests": [
                {
                    "request": "direct_attention person=alice object=cup",
                    "at_s": 5,
                    "outcome": "timeout",
                    "reason": "no attention",
                    "expect": "succeeded",
                    "ok": False,
                    "why": "outcome timeout",
                    "time_to_joint_attention_s": None,
                }
            ],
        }
    ]
    judge(rows)
    assert not rows[0]["passed"] and any("request direct_attention" in f for f in rows[0]["failures"])
    text = format_requests(rows)
    assert "visible: 0/1 succeeded" in text and "FAIL" in text


def test_random_scene_with_a_request():
    assert parse_random("random+requests:3:4") == (3, 4) and scenario_name("random+requests:3") == "random-3-4-requests"
    plain, sc = parse_scenario(random_scenario(1, 4)), parse_scenario(random_scenario(1, 4, requests=True))
    assert plain.world.T_world_objects.keys() == sc.world.T_world_objects.keys()  # the same scene
    assert all((plain.world.T_world_objects[n] == T).all() for n, T in sc.world.T_world_objects.items())
    assert plain.world.gazes == sc.world.gazes
    (r,) = sc.world.requests
    assert sc.world.responds_to_gaze is not None and r.expect in ("succeeded", "not_visible")
    assert r.at_s > max(g.at_s + g.hold_s for g in sc.world.gazes) and sc.world.duration_s > r.at_s + r.timeout_s


#: two_people's table with a world of two requests: bob (who sits still) is asked to look at a cup
#: behind the toolbox from his seat, then alice at the small box
BOB_HIDDEN_WORLD = """
world:
  seed: 1
  duration_s: 16.0
  robot: {pan_deg: 0.0, tilt_deg: 32.0}
  objects:
    toolbox: {position: [0.78, 0.30, 0.81], yaw_deg: 0}
    small_box: {position: [0.70, -0.02, 0.785], yaw_deg: 0}
    cup: {position: [0.80, 0.10, 0.795], yaw_deg: 0}
  person: alice
  responds_to_gaze: {probability: 1.0, latency_s: [0.4, 1.2], hold_s: 4.0}
  timeline:
    - {at_s: 1.0, look_at: toolbox, hold_s: 2.0, expect: toolbox}
    - {at_s: 4.0, request: {direct_attention: {person: bob, object: cup, timeout_s: 3.0}}, expect: not_visible,
       hidden_by: toolbox}
    - {at_s: 8.0, request: {direct_attention: {person: alice, object: small_box, timeout_s: 6.0}}, expect: succeeded}
"""


def bob_hidden(world: str = BOB_HIDDEN_WORLD):
    from shared_attention.sim.world import resolve

    head = Path(resolve("two_people")).read_text().split("\nworld:")[0]
    return parse_scenario(head.replace("name: two_people", "name: bob_hidden") + world)


class FakeClient:
    """attention_behaviour's direct_attention as a table: person -> the activity's result, an
    exception to raise, or None (the activity does not end before its wait is over)."""

    def __init__(self, results: dict):
        self.results = results

    def call(self, component, service, args, timeout_s=5.0):
        return {"activity_id": args["person"]}

    def wait_activity(self, component, activity_id, timeout_s):
        res = self.results[activity_id]
        if isinstance(res, Exception):
            raise res
        if res is None:
            time.sleep(0.3)
            return {"status": "running"}
        return {"status": "done", "result": res}


HIDDEN = {"outcome": "not_visible", "reason": "hidden_by: toolbox", "hidden_by": "toolbox"}
SUCCEEDED = {"outcome": "succeeded", "reason": "", "time_to_joint_attention_s": 1.32}


def _made(sc, results: dict, upto_s: float = 100.0, finish_s: float = 5.0) -> list[dict]:
    runner = RequestRunner(FakeClient(results), sc)
    runner.poll(upto_s)
    return runner.finish(finish_s)


def test_every_request_of_every_person_is_reported_acting_or_not():
    sc = bob_hidden()
    assert sc.world.actors == ("alice",)  # bob sits still
    sug = {"p_world": [0.95, 0.10, 0.795]}
    rows = _made(sc, {"bob": {**HIDDEN, "suggestion": sug}, "alice": SUCCEEDED})
    assert [(q["person"], q["outcome"]) for q in rows] == [("bob", "not_visible"), ("alice", "succeeded")]
    bob = rows[0]
    assert bob["expect"] == "not_visible" and bob["expect_hidden_by"] == "toolbox" and bob["hidden_by"] == "toolbox"
    assert bob["suggestion_seen"] in (True, False)  # the truth judged the spot for a person who does not act
    assert rows[1]["ok"] and rows[1]["time_to_joint_attention_s"] == 1.32


def test_a_wrong_occluder_for_bob_fails_the_run():
    rows = _made(bob_hidden(), {"bob": {**HIDDEN, "hidden_by": "small_box"}, "alice": SUCCEEDED})
    assert not rows[0]["ok"] and "hidden_by small_box != expected toolbox" in rows[0]["why"]
    judged = [{"scenario": "bob_hidden", "requests": rows}]
    judge(judged)
    assert any(f.startswith("request direct_attention person=bob") for f in judged[0]["failures"])


def test_requests_that_do_not_end_or_are_not_made_fail_with_the_reason():
    sc = bob_hidden()
    runner = RequestRunner(FakeClient({"bob": None, "alice": SUCCEEDED}), sc)
    runner.poll(5.0)  # bob's is made, alice's is still due when the session ends
    rows = runner.finish(0.05)
    assert [(q["person"], q["outcome"], q["ok"]) for q in rows] == [
        ("bob", "not_ended", False),
        ("alice", "not_made", False),
    ]
    assert "still running" in rows[0]["why"] and "the session ended first" in rows[1]["why"]
    time.sleep(0.4)  # bob's thread ends late: the request is reported once
    assert len(runner.rows) == 2


def test_a_failing_call_or_check_is_a_failed_row_not_a_lost_one():
    rows = _made(bob_hidden(), {"bob": TimeoutError("no reply"), "alice": {"outcome": "succeeded"}})
    assert rows[0]["outcome"] == "error" and not rows[0]["ok"] and "no reply" in rows[0]["why"]
    rows = _made(bob_hidden(), {"bob": {**HIDDEN, "suggestion": {"p_world": "not a point"}}, "alice": SUCCEEDED})
    assert rows[0]["outcome"] == "error" and "its check failed" in rows[0]["why"] and rows[1]["ok"]


def test_statements_that_cannot_be_checked_fail_the_request():
    world = BOB_HIDDEN_WORLD.replace("hidden_by: toolbox", "hidden_by: teapot").replace(
        "expect: succeeded}", "expect: succeeded, hidden_by: toolbox}"
    )
    sc = bob_hidden(world)
    bob, alice = sc.world.requests
    assert unchecked_statements(bob, sc.knowledge) == [
        "hidden_by 'teapot' names no object, obstacle or person of the knowledge"
    ]
    assert unchecked_statements(alice, sc.knowledge) == [
        "hidden_by 'toolbox' states a not_visible outcome, but expect is succeeded"
    ]
    rows = _made(sc, {"bob": {**HIDDEN, "hidden_by": "teapot"}, "alice": SUCCEEDED})
    assert all(not q["ok"] and q["why"].startswith("cannot be checked: hidden_by") for q in rows)
    assert unchecked_statements(load_scenario("direct_hidden").world.requests[0], sc.knowledge) == []


def test_the_truth_confirms_a_success_for_the_acting_person_only():
    def tick(t_s: float, person: str, attended: str) -> GroundTruth:
        pose = Pose([0.0, 0.0, 1.2], [0.0, 0.0, 0.0, 1.0])
        return GroundTruth(
            stamp_ns=int(t_s * 1e9), person=person, T_world_head=pose, objects=[], attended=attended, phase=0, t_s=t_s
        )

    base = {"at_s": 8.0, "timeout_s": 6.0, "object": "small_box", "outcome": "succeeded", "ok": True}
    seen = confirm_with_truth([{**base, "person": "alice"}], [tick(8.5, "alice", ""), tick(12.0, "alice", "small_box")])
    assert seen[0]["truth_attended"] is True and seen[0]["ok"]
    before = confirm_with_truth([{**base, "person": "alice"}], [tick(7.5, "alice", "small_box")])
    assert before[0]["truth_attended"] is False
    late = confirm_with_truth([{**base, "person": "alice"}], [tick(16.0, "alice", "small_box")])
    assert late[0]["truth_attended"] is False and not late[0]["ok"] and "attend no small_box" in late[0]["why"]
    still = confirm_with_truth([{**base, "person": "bob"}], [tick(9.5, "alice", "small_box")])
    assert still[0]["truth_attended"] is None and still[0]["ok"]


def test_each_request_goes_with_one_row_bobs_with_the_followed_persons():
    qs = [
        {
            "request": "direct_attention person=bob object=cup",
            "person": "bob",
            "at_s": 4.0,
            "outcome": "not_visible",
            "ok": True,
        },
        {
            "request": "direct_attention person=alice object=small_box",
            "person": "alice",
            "at_s": 8.0,
            "outcome": "succeeded",
            "ok": True,
        },
        {
            "request": "direct_attention person=carol object=cup",
            "person": "carol",
            "at_s": 9.0,
            "outcome": "timeout",
            "ok": True,
        },
    ]
    s = {
        "scenario": "x",
        "seed": 0,
        "requests": qs,
        "follow_person": "alice",
        "persons": {"alice": {"phases": 1}, "carol": {"phases": 1}},
    }
    rows = person_rows(s)
    assert [[q["person"] for q in r["requests"]] for r in rows] == [["bob", "alice"], ["carol"]]
    assert person_rows({"scenario": "x", "requests": qs})[0]["requests"] == qs
    text = format_requests(rows)
    assert text.count("person=bob") == 1 and text.count("person=alice") == 1
