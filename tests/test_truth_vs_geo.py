"""The simulator's truth (ray casts through pixel centres of its own eye camera) against GEO's
perspective taking (GL renders and exact silhouettes) on random scenes, both given the true
world: two independent implementations of the paper's Watch should agree to the pixel."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.random_scene import random_scenario
from shared_attention.sim.truth import TruthOracle
from shared_attention.sim.world import parse_scenario


@pytest.fixture(scope="module")
def differences():
    rows = []
    for seed in range(6):
        sc = parse_scenario(random_scenario(seed, 6), f"random {seed}")
        k = sc.knowledge
        player = WorldPlayer(k, sc.world)
        oracle = TruthOracle(k, width=320, height=240)
        world = WorldModel(k)
        mr = MentalRotation(list(world.elements.values()))
        person = k.person(sc.world.person)
        try:
            for t_s in np.linspace(1.5, sc.world.duration_s - 1.0, 8):
                st = player.state(float(t_s))
                for o in k.objects:
                    world.set_object(o.object_id, st.T_world_objects[o.name], 1)
                world.set_head(person.name, st.T_world_head, 1)
                world.set_neck(sc.world.pan_rad, sc.world.tilt_rad, 1)
                view = eye_view(person.name, st.T_world_head, person.p_head_eyes, person.fov_deg, 320, 240)
                geo = {
                    e.name: e
                    for e in assess(world, mr, view, viewer=world.person_ids[person.name]).elements
                    if e.kind == "object"
                }
                for w in oracle.see(st, sc.world.pan_rad, sc.world.tilt_rad):
                    g = geo.get(w.name)
                    if g is not None and min(g.pr_desired, w.pr_desired) >= 30:
                        rows.append(
                            (
                                seed,
                                float(t_s),
                                w.name,
                                w.watch,
                                g.watch,
                                w.pr_desired,
                                g.pr_desired,
                                abs(w.angle_rad - g.angle_rad),
                            )
                        )
        finally:
            mr.close()
    return rows


def test_truth_and_geo_agree_on_watch(differences):
    d = np.array([abs(r[3] - r[4]) for r in differences])
    assert len(d) >= 100
    assert float(np.median(d)) < 0.01, sorted(differences, key=lambda r: -abs(r[3] - r[4]))[:5]
    assert float(np.percentile(d, 95)) < 0.1
    partial = np.array([abs(r[3] - r[4]) for r in differences if 0.0 < r[3] < 1.0 or 0.0 < r[4] < 1.0])
    assert len(partial) >= 20 and float(np.median(partial)) < 0.01  # partly hidden ones too, not only 0 and 1
    # the same pixels: desired counts within a few per cent, the same angles to the line of sight
    ratio = np.array([r[5] / r[6] for r in differences])
    assert 0.97 < float(np.median(ratio)) < 1.03
    assert max(r[7] for r in differences) < 1e-3
