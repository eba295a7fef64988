"""The paper's cases, from their scenarios and their ground truth (sim.world / sim.player give
the true object poses and the head pose looking at each target; GEO itself never reads them)."""

from __future__ import annotations

import numpy as np
from shared_attention.modules.geo.attention import AttentionConfig, AttentionState
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import load_scenario

RATE_HZ = 30.0


def _play(name: str, t0_s: float, t1_s: float):
    """GEO fed with the true head and object poses of ``name`` from t0 to t1 at 30 Hz."""
    sc = load_scenario(name)
    k = sc.knowledge
    player = WorldPlayer(k, sc.world)
    world = WorldModel(k)
    mr = MentalRotation(list(world.elements.values()))
    person = k.person(sc.world.person)
    viewer = world.person_ids[person.name]
    att = AttentionState(AttentionConfig(mu=sc.world.truth.mu, cone_deg=person.cone_deg))
    out = []
    try:
        for t in np.arange(t0_s, t1_s, 1.0 / RATE_HZ):
            stamp = int(t * 1e9)
            st = player.state(float(t))
            for o in k.objects:
                world.set_object(o.object_id, st.T_world_objects[o.name], stamp)
            world.set_head(person.name, st.T_world_head, stamp)
            view = eye_view(person.name, st.T_world_head, person.p_head_eyes, person.fov_deg, 320, 240)
            a = assess(world, mr, view, viewer)
            out.append((float(t), st, {e.name: e for e in a.elements}, att.update(stamp, a.elements)))
    finally:
        mr.close()
    return sc, out


def _gaze(sc, target: str):
    return next(g for g in sc.world.gazes if g.target == target)


def test_occluded_cup_gives_the_toolbox_never_the_cup():
    sc, _ = _play("occluded_cup", 0.0, 0.04)
    g = _gaze(sc, "cup")
    sc, frames = _play("occluded_cup", g.at_s, g.at_s + 2.0)
    assert all(r.name != "cup" for _, _, _, r in frames)
    assert frames[-1][3].name == "toolbox"
    cup = frames[-1][2].get("cup")
    assert cup is None or cup.watch < sc.world.truth.mu
    assert any(ev.kind == "start" and ev.name == "toolbox" for _, _, _, r in frames for ev in r.events)


def test_laptop_gives_the_laptop_bottle_and_white_box_not_visible():
    sc, _ = _play("laptop", 0.0, 0.04)
    mu = sc.world.truth.mu
    for target in ("laptop", "white_box"):  # looking at the white box hidden behind the screen
        g = _gaze(sc, target)
        _, frames = _play("laptop", g.at_s + 0.8, g.at_s + 2.0)
        _, _, elements, result = frames[-1]
        assert result.name == "laptop", target
        for hidden in ("bottle", "white_box"):
            e = elements.get(hidden)
            assert e is None or e.watch < mu, (target, hidden, e)


def test_hand_occlusion_gives_the_laptop_watch_below_one_above_mu():
    sc, _ = _play("hand_occlusion", 0.0, 0.04)
    mu = sc.world.truth.mu
    g = _gaze(sc, "laptop")
    _, frames = _play("hand_occlusion", g.at_s + 0.8, g.at_s + 2.0)
    _, _, elements, result = frames[-1]
    assert result.name == "laptop"
    laptop = elements["laptop"]
    assert mu <= laptop.watch < 1.0, laptop
    assert laptop.pr_hidden > 0
