"""bench/geo_replay.py: a scoring record's inputs through GEO's engine, with and without view reuse."""

from __future__ import annotations

import gzip
import json

import msgspec
import numpy as np
from shared_attention.bench.geo_inputs import FACE_TO_FACE_OBJECTS, head_looking_at
from shared_attention.bench.geo_replay import replay
from shared_attention.interfaces.messages import JointState
from shared_attention.scene.scenario import load_knowledge


def _record(tmp_path, seconds: float = 1.5):
    """face_to_face: Alice looks at the cup, then at the toolbox, her head trembling by 0.2 deg."""
    k = load_knowledge("face_to_face")
    rng = np.random.default_rng(0)
    t0 = 10**18
    heads, joints = [], []
    for i in range(int(seconds * 120)):
        t = t0 + i * 8_333_333
        target = np.array(FACE_TO_FACE_OBJECTS["cup" if i < 90 else "toolbox"])
        hp = head_looking_at(k, "alice", target + rng.normal(scale=0.004, size=3), t)
        heads.append([t + 1_000_000, msgspec.to_builtins(hp, enc_hook=float)])
        if i % 2 == 0:
            js = JointState(stamp_ns=t, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0.0, 0.0])
            joints.append([t, msgspec.to_builtins(js, enc_hook=float)])
    objects = [
        {"object_id": o.object_id, "name": o.name, "T_world_object": [FACE_TO_FACE_OBJECTS[o.name], [0, 0, 0, 1]]}
        for o in k.objects
    ]
    rec = {"head_poses": heads, "joints": joints, "truth": [[t0, {"objects": objects}]]}
    (tmp_path / "scoring_record.msgpack.gz").write_bytes(gzip.compress(msgspec.msgpack.encode(rec)))
    (tmp_path / "launch.json").write_text(json.dumps({"scenario": "face_to_face"}))
    return tmp_path


def test_replay_decides_the_same_with_and_without_view_reuse(tmp_path):
    run = _record(tmp_path)
    r = replay(run)
    every = replay(run, reuse_px=0.0)
    assert r["person_cycles"] == every["person_cycles"] >= 40  # 30 Hz over 1.5 s
    assert r["decisions"] == every["decisions"]
    assert r["reused"] > 0 and every["reused"] < r["reused"]
    attended = [d[2] for d in r["decisions"]]
    ids = {o.name: o.object_id for o in load_knowledge("face_to_face").objects}
    cup, toolbox = ids["cup"], ids["toolbox"]
    assert cup in attended and attended[-1] == toolbox
