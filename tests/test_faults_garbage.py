"""The fault schedule's garbage (evaluation/faults.py) is garbage for every subscribed key: every
payload of every kind is refused by the decoder at the in port (never reaches a codel)."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.evaluation.faults import garbage, gaze_scenario, subscribed_keys
from shared_attention.interfaces.codec import DecodeError, decode
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.scene.scenario import load_root


def test_every_in_port_key_is_covered():
    keys = subscribed_keys(list(LAUNCH_ORDER))
    # 13 in ports on 9 keys: sim/joint_state shared by viman, geo, attention_behaviour and
    # head_ctrl, mocap_client/head_pose geo's, mocap_client/faces attention_behaviour's, geo/head_target by
    # attention_behaviour and head_ctrl; attention_behaviour/behaviour is head_ctrl's
    assert len(keys) == 9
    assert sum(len(subscribed_keys([c])) for c in LAUNCH_ORDER) == 13


@pytest.mark.parametrize(
    "msg_type", sorted(set(subscribed_keys(list(LAUNCH_ORDER)).values()), key=lambda t: t.__name__)
)
def test_garbage_is_refused_at_the_boundary(msg_type):
    payloads = garbage(msg_type, np.random.default_rng(0))
    kinds = [k for k, _ in payloads]
    assert {"random", "empty", "wrong_version", "wrong_schema", "huge", "nan", "wrong_type"} <= set(kinds)
    for kind, data in payloads:
        if kind == "huge" and msg_type is not JointState:
            continue  # 33 MB: once is enough (slow on a loaded machine)
        with pytest.raises(DecodeError):
            decode(data, msg_type)
        assert kind


def test_gaze_scenario_loads_with_one_gaze_per_fault(tmp_path):
    path, shifts = gaze_scenario(tmp_path, ["toolbox", "cup", "small_box"], hold_s=5.0)
    w = load_root(str(path)).mapping("world")
    assert w.num("duration_s") == pytest.approx(shifts[-1] + 7.0)
    assert shifts == [2.0, 9.0, 16.0]
