"""GEO's work alongside the render (modules/geo/alongside.py): where a job runs, what it returns."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
from shared_attention.bench.geo import crowded
from shared_attention.modules.geo import alongside, perspective
from shared_attention.modules.geo.alongside import Chooser, Job
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.scene.scenario import load_knowledge


@pytest.fixture(autouse=True)
def own_helper(monkeypatch):
    """A helper thread of this test's, made from the test's thread (at its niceness), on a queue
    of its own: what other tests left behind does not decide where these jobs run."""
    import queue

    monkeypatch.setattr(alongside, "_QUEUE", queue.SimpleQueue())
    monkeypatch.setattr(alongside, "_HELPER", None)
    alongside.start_helper()


@pytest.fixture(scope="module")
def geo_scene():
    """face_to_face's person looking at twelve objects on the table, and the renderer."""
    k, poses = crowded(load_knowledge("face_to_face"), 12, seed=3)
    world = WorldModel(k)
    for oid, T in poses.items():
        world.set_object(oid, T, 0)
    person = k.persons[0]
    T_head = person.T_world_head_nominal()
    world.set_head(person.name, T_head, 0)
    mr = MentalRotation(list(world.elements.values()))
    yield (
        world,
        mr,
        eye_view(person.name, T_head, person.p_head_eyes, person.fov_deg, 320, 240),
        world.person_ids[person.name],
    )
    mr.close()


def test_a_started_job_runs_in_the_helper_thread_and_its_value_comes_back():
    job = Job(lambda: threading.get_ident())
    job.start()
    job.start()  # a second start does nothing
    assert job.result() != threading.get_ident()
    assert job.result() == job.result()


def test_a_job_never_started_runs_in_the_caller():
    job = Job(lambda: threading.get_ident())
    assert job.result() == threading.get_ident()


def test_an_exception_in_the_helper_is_raised_to_the_caller_and_the_helper_lives_on():
    def fail():
        raise ValueError("bad geometry")

    job = Job(fail)
    job.start()
    with pytest.raises(ValueError, match="bad geometry"):
        job.result()
    again = Job(lambda: 42)
    again.start()
    assert again.result() == 42
    assert alongside._HELPER is not None and alongside._HELPER.is_alive()


class _Forced:
    """A chooser that always answers the same."""

    def __init__(self, alongside: bool) -> None:
        self.value = alongside

    def alongside(self, key) -> bool:
        return self.value

    def record(self, key, alongside: bool, seconds: float) -> None:
        pass


def test_the_silhouettes_are_projected_in_the_helper_while_the_render_runs_and_count_the_same(geo_scene, monkeypatch):
    """The fast method's silhouettes come from the helper thread, started by the render itself,
    and give every element the counts of the same assessment done in one thread."""
    world, mr, view, viewer = geo_scene
    threads = []
    real = perspective._projected

    def traced(*args):
        threads.append(threading.get_ident())
        return real(*args)

    monkeypatch.setattr(perspective, "_projected", traced)
    monkeypatch.setattr(perspective, "ALONGSIDE", _Forced(True))
    overlapped = perspective.assess(world, mr, view, viewer, "fast")
    assert threads and threads[0] != threading.get_ident()
    monkeypatch.setattr(perspective, "ALONGSIDE", _Forced(False))
    mr.silhouette_cache = None  # projected again, not taken from the cache
    inline = perspective.assess(world, mr, view, viewer, "fast")
    assert threads[-1] == threading.get_ident()
    got = {e.element_id: (e.pr_visible, e.pr_desired) for e in overlapped.elements}
    want = {e.element_id: (e.pr_visible, e.pr_desired) for e in inline.elements}
    assert got == want and len(got) >= 3
    assert np.array_equal(overlapped.ids, inline.ids)


def test_the_chooser_tries_both_ways_then_keeps_the_faster_and_tries_the_other_now_and_then():
    c = Chooser(explore=8, warm=2, weight=0.5)
    cost = {False: 2e-3, True: 1e-3}  # alongside pays
    ways = []
    for _ in range(40):
        way = c.alongside("view")
        ways.append(way)
        c.record("view", way, cost[way])
    assert ways[:4] == [False, True, False, True]  # warming: each way twice, inline first
    assert 30 <= sum(ways[4:]) < 36  # alongside, but for one call in 8
    cost = {False: 1e-3, True: 3e-3}  # the second core got busy: alongside now loses
    later = []
    for _ in range(40):
        way = c.alongside("view")
        later.append(way)
        c.record("view", way, cost[way])
    assert sum(later[-24:]) <= 3
    inline_s, along_s = c.means("view")
    assert inline_s == pytest.approx(1e-3) and along_s > 2e-3
    assert c.means("other view") == (None, None)


def test_a_job_from_a_thread_of_another_niceness_runs_in_that_thread():
    """GEO's place task runs at +10: its jobs must not run in (nor wait behind) the helper that
    serves the assessment at 0."""
    seen = {}  # the helper: made from this thread, at its niceness (own_helper)

    def nicer_thread():
        os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) + 5)  # this thread only
        job = Job(lambda: threading.get_ident())
        job.start()
        seen["ran_in"], seen["caller"] = job.result(), threading.get_ident()

    t = threading.Thread(target=nicer_thread)
    t.start()
    t.join(10)
    assert seen["ran_in"] == seen["caller"]
    job = Job(lambda: threading.get_ident())  # this thread's niceness: the helper's
    job.start()
    assert job.result() != threading.get_ident()
