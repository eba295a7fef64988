"""GEO's cycle without Zenoh: bad inputs are refused with counted errors and it keeps working."""

from __future__ import annotations

import dataclasses

import msgspec
import numpy as np
import pytest
from shared_attention.bench.geo_inputs import FACE_TO_FACE_OBJECTS, head_looking_at, object_poses
from shared_attention.interfaces.messages import HeadPose, JointState, ObjectPose, ObjectPoses, Pose
from shared_attention.modules.geo.attention import AttentionConfig
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.world_model import GeoInputError
from shared_attention.scene.objects import ObjectModel, Part
from shared_attention.scene.scenario import load_knowledge

OBJECTS = FACE_TO_FACE_OBJECTS


def _head(k, target: str, stamp: int, person: str = "alice") -> HeadPose:
    return head_looking_at(k, person, OBJECTS[target], stamp)


def _cycle(engine, now_ns: int):
    """One whole GEO cycle, as the component runs it: decide, then the robot's shared check."""
    cycles = engine.decide(now_ns)
    for c in cycles:
        engine.share(c)
    return cycles


def _objects(k, stamp: int, **override) -> ObjectPoses:
    return object_poses(k, OBJECTS | override, stamp)


@pytest.fixture(scope="module")
def engine():
    k = load_knowledge("face_to_face")
    eng = GeoEngine(k, 160, 120, 80, 60, config=AttentionConfig(mu=0.5, cone_deg=30, dwell_s=0.2))
    yield eng
    eng.mr.close()


def _run(eng, k, target: str, t0: int, n: int = 12):
    cycles = []
    for i in range(n):
        stamp = t0 + i * 33_000_000
        eng.on_head_pose(_head(k, target, stamp), stamp)
        cycles += _cycle(eng, stamp)
    return cycles


def test_engine_attends_and_targets_with_head_stamp(engine):
    k = engine.knowledge
    assert engine.on_objects(_objects(k, 1)) == []
    engine.on_joint_state(
        JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0])
    )
    cycles = _run(engine, k, "small_box", 10**9)
    last = cycles[-1]
    assert last.attention.name == "small_box"
    assert last.head_target.valid and last.head_target.stamp_ns == last.attention.stamp_ns
    assert np.allclose(last.head_target.p_world, OBJECTS["small_box"])
    assert any(e.kind == "start" for c in cycles for e in c.events)
    seen = {e.name: e for e in engine.latest_visibility["alice"].elements}
    assert seen["small_box"].visible and seen["table"].kind == "obstacle"
    assert "hrp2/left" in engine.latest_visibility  # the shared-attention check ran


def test_bad_inputs_are_refused_counted_and_it_keeps_running(engine):
    k = engine.knowledge
    before = dict(engine.rejected)
    nan = msgspec.structs.replace(_head(k, "cup", 2 * 10**9), T_world_head=Pose((float("nan"), 0.0, 1.2), (0, 0, 0, 1)))
    with pytest.raises(GeoInputError, match="alice"):
        engine.on_head_pose(nan, 2 * 10**9)
    with pytest.raises(GeoInputError, match="unknown person"):
        engine.on_head_pose(msgspec.structs.replace(_head(k, "cup", 1), person="bob"), 1)
    errs = engine.on_objects(_objects(k, 2, cup=[250.0, 0.0, 0.8]))
    assert len(errs) == 1 and "far outside the scene" in errs[0] and "cup" in errs[0]
    with pytest.raises(GeoInputError, match="joint state"):
        engine.on_joint_state(JointState(stamp_ns=1, names=["pan"], position_rad=[0.0], velocity_rad_s=[0.0]))
    assert engine.rejected["head_pose"] == before.get("head_pose", 0) + 2
    assert engine.rejected["objects"] == before.get("objects", 0) + 1
    assert engine.rejected["joint_state"] == before.get("joint_state", 0) + 1
    assert np.allclose(engine.world.objects[3].T_world_object[:3, 3], OBJECTS["cup"])  # kept its last pose
    cycles = _run(engine, k, "toolbox", 3 * 10**9)
    assert cycles[-1].attention.name == "toolbox"


def test_stale_head_pose_keeps_attention(engine):
    k = engine.knowledge
    cycles = _run(engine, k, "toolbox", 5 * 10**9)
    assert cycles[-1].attention.name == "toolbox"
    later = _cycle(engine, 5 * 10**9 + 2 * 10**9)  # no head pose for 2 s
    assert later[0].attention.input_stale and later[0].attention.name == "toolbox"
    assert later[0].head_target is None


def test_degenerate_mesh_is_left_out_with_an_error():
    k = load_knowledge("face_to_face")
    flat = ObjectModel(9, "flat", (Part("box", np.array([0.1, 0.1, 0.0])),), (0.5, 0.5, 0.5))
    eng = GeoEngine(dataclasses.replace(k, objects=k.objects + (flat,)), 80, 60, 40, 30)
    try:
        assert len(eng.mesh_errors) == 1 and "flat" in eng.mesh_errors[0]
        assert 9 not in eng.world.elements and 1 in eng.world.elements
        errs = eng.on_objects(
            ObjectPoses(
                stamp_ns=1,
                objects=[
                    ObjectPose(
                        object_id=9,
                        name="flat",
                        T_world_object=Pose((0.7, 0.0, 0.8), (0, 0, 0, 1)),
                        last_seen_ns=1,
                        confidence=1.0,
                    )
                ],
            )
        )
        assert errs and "not in the object catalogue" in errs[0] and eng.rejected["objects"] == 1
    finally:
        eng.mr.close()


def test_set_fixed_validates(engine):
    with pytest.raises(GeoInputError, match="unknown"):
        engine.set_fixed(["nope"])
    assert engine.set_fixed(["table", "floor", "toolbox"]) == ["floor", "table", "toolbox"]
    assert engine.set_fixed(["table", "floor"]) == ["floor", "table"]


def test_the_head_target_is_decided_before_the_robot_views_are_rendered(engine):
    """``decide`` renders the person's view once and settles the head target; only ``share``
    renders the robot's cameras (off the marker-to-target path) and fills ``shared``."""
    k = engine.knowledge
    engine.on_objects(_objects(k, 1))
    engine.on_joint_state(
        JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0])
    )
    _run(engine, k, "cup", 50 * 10**9)
    engine._shared_cache = {}  # ask the robot's cameras again
    engine.views.forget()  # and render the views again (the poses repeat exactly)
    stamp = 51 * 10**9
    engine.on_head_pose(_head(k, "cup", stamp), stamp)
    renders = engine.mr.renders
    (c,) = engine.decide(stamp)
    assert engine.mr.renders - renders == 1  # the person's view only
    assert c.head_target.valid and c.head_target.name == "cup" and not c.attention.shared
    assert c.robot_views == []
    target = c.head_target
    engine.share(c)
    assert engine.mr.renders - renders > 2 and len(c.robot_views) == len(k.robot.cameras)
    assert c.head_target is target  # unchanged by the check


def test_inputs_from_an_unsynced_clock_are_stale(engine):
    """A publisher whose clock is not reconciled with the router host's (clock_unsynced): its head
    pose counts as stale (attention kept, no head target), its objects and joints are not applied."""
    k = engine.knowledge
    assert engine.on_objects(_objects(k, 1)) == []
    cycles = _run(engine, k, "toolbox", 90 * 10**9, n=30)
    assert cycles[-1].attention.name == "toolbox" and not cycles[-1].attention.input_stale
    t = 90 * 10**9 + 30 * 33_000_000
    flagged = msgspec.structs.replace(_head(k, "cup", t), clock_unsynced=True)
    engine.on_head_pose(flagged, t)
    out = _cycle(engine, t)
    assert out[0].attention.input_stale and out[0].attention.name == "toolbox"
    assert out[0].head_target is None
    moved = msgspec.structs.replace(_objects(k, t, cup=[0.9, 0.4, 0.8]), clock_unsynced=True)
    assert engine.on_objects(moved) == []
    assert np.allclose(engine.world.objects[3].T_world_object[:3, 3], OBJECTS["cup"])  # not applied
    assert engine.rejected["objects_clock_unsynced"] == 1
