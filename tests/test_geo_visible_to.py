"""GEO's visible_to without Zenoh: visible, hidden_by, outside_field_of_view, and the suggested spot
checked by a fresh assessment of the person's view with the object moved there."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.bench.geo_inputs import head_looking_at, object_poses
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.visible_to import seen_by, visible_to
from shared_attention.modules.geo.world_model import GeoInputError
from shared_attention.scene.scenario import load_knowledge

# occluded_cup's world: the toolbox hides the cup from alice
OCCLUDED = {"toolbox": [0.73, 0.02, 0.85], "cup": [0.56, 0.02, 0.775], "small_box": [0.70, -0.38, 0.785]}


def _engine(positions: dict, look_at):
    k = load_knowledge("occluded_cup")
    eng = GeoEngine(k)
    eng.on_objects(object_poses(k, positions))
    eng.on_head_pose(head_looking_at(k, "alice", look_at, 1), 1)
    return eng


def test_visible_object():
    eng = _engine(OCCLUDED, OCCLUDED["small_box"])
    r = visible_to(eng, "alice", "small_box")
    assert r["visible"] and r["reason"] == "" and r["watch"] >= eng.config.mu and r["suggestion"] is None


def test_hidden_by_the_toolbox_and_the_suggested_spot_is_seen():
    eng = _engine(OCCLUDED, OCCLUDED["cup"])
    r = visible_to(eng, "alice", "cup", reach_m=0.9)
    assert not r["visible"] and r["reason"] == "hidden_by: toolbox" and r["hidden_by"] == "toolbox"
    sug = r["suggestion"]
    assert sug is not None and sug["p_world"] is not None, sug
    p = np.array(sug["p_world"])
    assert 0 < sug["distance_m"] <= 0.5 and abs(p[2] - OCCLUDED["cup"][2]) < 1e-6
    # the world model was restored, and the person does see the cup at the spot
    assert not seen_by(eng, "alice", "cup").visible
    moved = dict(OCCLUDED, cup=list(p))
    eng2 = _engine(moved, OCCLUDED["cup"])
    s = seen_by(eng2, "alice", "cup")
    assert s.visible and s.watch >= eng2.config.mu


def test_visible_from_where_she_is_even_looking_elsewhere():
    eng = _engine(OCCLUDED, [0.70, 0.60, 0.80])  # looking to one side: the small box is in her field of view
    assert visible_to(eng, "alice", "small_box")["visible"]


def test_outside_the_field_of_view():
    eng = _engine(OCCLUDED, [1.55, 2.0, 1.2])  # looking sideways along the table edge, 90 degrees off
    r = visible_to(eng, "alice", "small_box", suggest=False)
    assert not r["visible"] and r["reason"] == "outside_field_of_view" and r["suggestion"] is None


def test_bad_names_are_clear_errors():
    eng = _engine(OCCLUDED, OCCLUDED["cup"])
    with pytest.raises(GeoInputError, match="unknown object 'mug'"):
        visible_to(eng, "alice", "mug")
    with pytest.raises(GeoInputError, match="unknown person 'zoe'"):
        visible_to(eng, "zoe", "cup")
