"""GEO's work alongside the render (modules/geo/alongside.py): where a job runs, what it returns."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from bench.geo import crowded
from modules.geo import alongside, perspective
from modules.geo.alongside import Job
from modules.geo.mental_rotation import MentalRotation
from modules.geo.view import eye_view
from modules.geo.world_model import WorldModel
from scene.scenario import load_knowledge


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


def test_the_silhouettes_are_projected_in_the_helper_while_the_render_runs_and_count_the_same(geo_scene, monkeypatch):
    """The fast method's silhouettes come from the helper thread, started by the render itself,
    and give every element the counts of the same assessment done in one thread."""
    world, mr, view, viewer = geo_scene
    threads = []
    real = perspective._silhouettes_of

    def traced(*args):
        threads.append(threading.get_ident())
        return real(*args)

    monkeypatch.setattr(perspective, "_silhouettes_of", traced)
    overlapped = perspective.assess(world, mr, view, viewer, "fast")
    assert threads and threads[0] != threading.get_ident()
    monkeypatch.setattr(alongside.Job, "start", lambda self: None)  # never handed over: runs inline
    mr.silhouette_cache = None  # projected again, not taken from the cache
    inline = perspective.assess(world, mr, view, viewer, "fast")
    assert threads[-1] == threading.get_ident()
    got = {e.element_id: (e.pr_visible, e.pr_desired) for e in overlapped.elements}
    want = {e.element_id: (e.pr_visible, e.pr_desired) for e in inline.elements}
    assert got == want and len(got) >= 3
    assert np.array_equal(overlapped.ids, inline.ids)
